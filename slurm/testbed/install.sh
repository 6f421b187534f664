#!/usr/bin/env bash
# Install a one-node SLURM test cluster's packages (Debian 12: SLURM 22.05 + munge), as root.
# Package scripts start no daemons (a policy-rc.d that says no): up.sh starts them. Idempotent.
set -euo pipefail

packages=(slurmctld slurmd slurm-client munge)
missing=()
for p in "${packages[@]}"; do
  [ "$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null)" = installed ] || missing+=("$p")
done

if [ ${#missing[@]} -gt 0 ]; then
  policy=/usr/sbin/policy-rc.d
  if [ ! -e "$policy" ]; then  # keep one that is there (container images ship one)
    printf '#!/bin/sh\nexit 101\n' > "$policy"
    chmod 755 "$policy"
    trap 'rm -f "$policy"' EXIT
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
dpkg-query -W -f='${Package} ${Version}\n' "${packages[@]}"
