"""`evogen-dist`: the Hydra entry point, the same on one rank or under mpirun / srun.

Only rank 0 runs Hydra (composition, output directory, logging, multirun); the other ranks
serve evaluations and receive each job's resolved config from it. Bad input is one line on
stderr and exit code 2; see driver.EXIT_* for the other codes.
"""

from __future__ import annotations

import os

# Before numpy loads: one BLAS/OpenMP thread per rank, or ranks fight for the cores.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Any  # noqa: E402

PROG = "evogen-dist"
def fail(message: str) -> None:
    print(f"{PROG}: error: {' '.join(message.split())}", file=sys.stderr)


def _flatten_error(exc: BaseException) -> str:
    """Hydra and OmegaConf errors span several lines; make them one, with their cause."""
    text = str(exc)
    if exc.__cause__ is not None and str(exc.__cause__) not in text:
        text += "\n" + str(exc.__cause__).split("\n    full_key")[0]
    pieces: list[str] = []
    for line in (raw.strip() for raw in text.splitlines()):
        if line.startswith("Config search path"):
            break
        if not line:
            continue
        if pieces and pieces[-1].endswith(":"):
            pieces[-1] += " " + line
        elif pieces and pieces[-1].endswith(tuple("abcdefghijklmnopqrstuvwxyz_0123456789")) \
                and ":" in pieces[-1] and " " not in line:
            pieces[-1] += ", " + line  # a list of options
        else:
            pieces.append(line)
    return "; ".join(pieces)


def _parse_command_line(argv: list[str]):
    """(Hydra's parsed arguments, the overrides with each sweep reduced to its first value)."""
    from hydra._internal.utils import get_args_parser
    from hydra.core.override_parser.overrides_parser import OverridesParser

    args = get_args_parser().parse_args(argv)
    overrides = []
    for override in OverridesParser.create().parse_overrides(args.overrides):
        key = override.get_key_element()
        if key.lstrip("+~").startswith("hydra"):
            continue
        if override.is_sweep_override():
            first = next(iter(override.sweep_string_iterator()))
            overrides.append(f"{key}={first}")
        else:
            overrides.append(override.input_line)
    return args, overrides


def check_command_line(argv: list[str]) -> None:
    """Compose and check the config before Hydra starts a job, so that any mistake is a
    one-line error (raises ValueError with that line). Honours --config-dir, --config-path
    and --config-name as the job will."""
    from hydra import compose, initialize_config_dir, initialize_config_module
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from evogen_dist.config import check_key, register_configs, to_typed

    try:
        args, overrides = _parse_command_line(argv)
        if args.help or args.hydra_help or args.cfg or args.info or args.shell_completion:
            return
        for override in overrides:
            check_key(override.split("=", 1)[0].lstrip("+~"))
        if args.config_dir:
            overrides.append(f"hydra.searchpath=[file://{os.path.abspath(args.config_dir)}]")
        register_configs()
        init = (initialize_config_dir(os.path.abspath(args.config_path), version_base="1.3")
                if args.config_path else
                initialize_config_module("evogen_dist.conf", version_base="1.3"))
        with init:
            to_typed(compose(args.config_name or "config", overrides=overrides))
    except (HydraException, OmegaConfBaseException) as exc:
        raise ValueError(_flatten_error(exc)) from None


# How the master ends after a job: normally; without HDF5's clean-up, after a failed write to
# the run file (it would only fail again flushing it, and can crash; the complete generations
# are on disk already); or with MPI_Abort, after a rank stopped answering (nothing else ends it).
EXIT, LEAVE_THE_FILE_ALONE, ABORT_THE_RANKS = "exit", "leave the file alone", "abort the ranks"


@dataclass
class _Session:
    """What Hydra's task function `job` runs with in this process: rank 0's MPI world, its
    stop request, the command line the run files record, and the multirun's outcome."""

    cluster: Any
    stop: Any
    command: str
    codes: list[int] = field(default_factory=list)
    ending: str = EXIT  # once not EXIT, the remaining jobs of a multirun are skipped


_SESSION: _Session | None = None


def _master(cluster, stop) -> tuple[int, str]:
    """Run the command line's jobs on rank 0: (exit code, how to end)."""
    global _SESSION
    import hydra

    from evogen_dist import driver
    from evogen_dist.config import register_configs

    try:
        check_command_line(sys.argv[1:])
    except ValueError as exc:
        fail(str(exc))
        return driver.EXIT_BAD_INPUT, EXIT
    register_configs()
    _SESSION = session = _Session(cluster, stop, " ".join([PROG] + sys.argv[1:]))
    hydra.main(version_base="1.3", config_path="pkg://evogen_dist.conf",
               config_name="config")(job)()
    return max(session.codes, default=driver.EXIT_OK), session.ending


def job(dict_cfg) -> int:
    """Hydra's task function: one run, on rank 0 of this process's MPI world; returns its exit
    code. Module-level, so that a launcher pickles it by name: in a task of Hydra's submitit
    launcher (a process of its own, no session yet) it joins its SLURM job's MPI world first
    (_submitit_task)."""
    from hydra.core.hydra_config import HydraConfig

    from evogen_dist import driver, styles
    from evogen_dist.cluster import RankUnresponsive
    from evogen_dist.config import ConfigError, to_typed
    from evogen_dist.resume import ResumeMismatch, resumed_config
    from evogen_dist.runlog import RunLogError, RunLogWriteError

    session = _SESSION
    if session is None:
        return _submitit_task(dict_cfg)
    if session.ending != EXIT:
        return driver.EXIT_OK
    try:
        cfg = to_typed(dict_cfg)
        overrides = list(HydraConfig.get().overrides.task)
        if cfg.resume:
            cfg = resumed_config(cfg, overrides)  # its style is in its phase offsets
        else:
            cfg = styles.resolve(cfg)
        code = driver.run_master(cfg, session.cluster, session.command, session.stop)
    except RunLogWriteError as exc:
        fail(f"{exc}; once the cause is fixed, continue with: {PROG} resume={exc.path}")
        code, session.ending = driver.EXIT_INTERRUPTED, LEAVE_THE_FILE_ALONE
    except RankUnresponsive as exc:
        fail(str(exc))
        code, session.ending = driver.EXIT_INTERRUPTED, ABORT_THE_RANKS
    except (ConfigError, RunLogError, ResumeMismatch) as exc:
        fail(str(exc))
        code = driver.EXIT_BAD_INPUT
    session.codes.append(code)
    return code


def _submitit_task(dict_cfg) -> int:
    """One task of a SLURM job that Hydra's submitit launcher started with srun, one per MPI
    rank (slurm/hydra/launcher/evogen_submitit.yaml): build the MPI world here, from srun's
    PMI, and run the job on its rank 0 while the others serve it, as under mpirun."""
    global _SESSION
    from hydra.core.hydra_config import HydraConfig

    from evogen_dist import driver, protocol
    from evogen_dist.cluster import Cluster
    from evogen_dist.stopping import StopRequest

    stop = StopRequest().install()  # over submitit's own handlers (its USR2 before the limit)
    cluster = Cluster()
    if not cluster.is_master:
        return protocol.serve(cluster)
    _SESSION = session = _Session(
        cluster, stop, " ".join([PROG, *HydraConfig.get().overrides.task]))
    code = driver.EXIT_FAILED
    try:
        code = job(dict_cfg)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        if session.ending == ABORT_THE_RANKS:
            cluster.abort(code)
        end(cluster, code)
    if session.ending == LEAVE_THE_FILE_ALONE:
        os._exit(code)
    return code


def end(cluster, code: int) -> None:
    """Master: end the job on every rank with exit code `code`; a rank that does not leave
    (stopped) is named and the job aborted with the same code, instead of hanging at exit."""
    from evogen_dist import protocol

    stuck = protocol.shutdown(cluster, code, protocol.LEAVE_WITHIN_S)
    if stuck:
        fail(f"rank {stuck[0]} on host {cluster.hosts[stuck[0]]} did not leave the job within "
             f"{protocol.LEAVE_WITHIN_S:g} s of its end; ending it")
        sys.stderr.flush()
        cluster.abort(code)


def main() -> None:
    from evogen_dist.stopping import StopRequest

    stop = StopRequest().install()
    from evogen_dist import driver, protocol
    from evogen_dist.cluster import Cluster

    cluster = Cluster()
    if not cluster.is_master:
        sys.exit(protocol.serve(cluster))
    code, ending = driver.EXIT_FAILED, EXIT
    try:
        code, ending = _master(cluster, stop)
    except SystemExit as exc:  # Hydra exits for --help and its own errors
        code = exc.code if isinstance(exc.code, int) else driver.EXIT_FAILED
    except KeyboardInterrupt:  # Ctrl-C twice: the run file holds every finished generation
        print(f"{PROG}: stopped at once (second Ctrl-C)", file=sys.stderr)
        cluster.abort(130)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        if ending == ABORT_THE_RANKS:
            cluster.abort(code)
        end(cluster, code)
    if ending == LEAVE_THE_FILE_ALONE:
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    main()
