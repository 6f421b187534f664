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


def _master(cluster, stop) -> int:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    from evogen_dist import driver
    from evogen_dist.cluster import RankUnresponsive
    from evogen_dist.config import ConfigError, register_configs, to_typed
    from evogen_dist.resume import ResumeMismatch, resumed_config
    from evogen_dist.runlog import RunLogError, RunLogWriteError

    try:
        check_command_line(sys.argv[1:])
    except ValueError as exc:
        fail(str(exc))
        return driver.EXIT_BAD_INPUT
    register_configs()
    codes: list[int] = []
    write_failed: list[str] = []  # a run file that could not be written: no more jobs
    unresponsive: list[str] = []  # a rank stopped answering: no more jobs, abort them all

    @hydra.main(version_base="1.3", config_path="pkg://evogen_dist.conf", config_name="config")
    def job(dict_cfg) -> None:
        if write_failed or unresponsive:
            return
        try:
            cfg = to_typed(dict_cfg)
            overrides = list(HydraConfig.get().overrides.task)
            if cfg.resume:
                cfg = resumed_config(cfg, overrides)
            codes.append(driver.run_master(cfg, cluster, " ".join([PROG] + sys.argv[1:]), stop))
        except RunLogWriteError as exc:
            fail(f"{exc}; once the cause is fixed, continue with: {PROG} resume={exc.path}")
            codes.append(driver.EXIT_INTERRUPTED)
            write_failed.append(str(exc.path))
        except RankUnresponsive as exc:
            fail(str(exc))
            codes.append(driver.EXIT_INTERRUPTED)
            unresponsive.append(str(exc))
        except (ConfigError, RunLogError, ResumeMismatch) as exc:
            fail(str(exc))
            codes.append(driver.EXIT_BAD_INPUT)

    job()
    if write_failed:
        raise _LeaveTheFileAlone
    if unresponsive:
        raise _AbortTheRanks
    return max(codes, default=driver.EXIT_OK)


class _LeaveTheFileAlone(Exception):
    """A write to the run file failed: end the process without HDF5's own clean-up, which
    would only fail again flushing the file (and can crash); its complete generations are on
    disk already."""


class _AbortTheRanks(Exception):
    """A rank stopped answering: only MPI_Abort ends it (and with it, every rank)."""


def main() -> None:
    from evogen_dist.stopping import StopRequest

    stop = StopRequest().install()
    from evogen_dist import driver, protocol
    from evogen_dist.cluster import Cluster

    cluster = Cluster()
    if not cluster.is_master:
        sys.exit(protocol.serve(cluster))
    code, leave_the_file_alone = driver.EXIT_FAILED, False
    try:
        code = _master(cluster, stop)
    except SystemExit as exc:  # Hydra exits for --help and its own errors
        code = exc.code if isinstance(exc.code, int) else driver.EXIT_FAILED
    except KeyboardInterrupt:  # Ctrl-C twice: the run file holds every finished generation
        print(f"{PROG}: stopped at once (second Ctrl-C)", file=sys.stderr)
        cluster.abort(130)
    except _LeaveTheFileAlone:
        code, leave_the_file_alone = driver.EXIT_INTERRUPTED, True
    except _AbortTheRanks:
        sys.stdout.flush()
        sys.stderr.flush()
        cluster.abort(driver.EXIT_INTERRUPTED)
    finally:
        protocol.shutdown(cluster, code)
    if leave_the_file_alone:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    main()
