"""Typed exceptions. Each message says what was wrong and what to do about it."""


class RX200Error(Exception):
    """Base class of every error raised on purpose by rx200_learn."""


class ConfigError(RX200Error, ValueError):
    """A configuration file or value is malformed or inconsistent (message names the file and key)."""


class UnreachableError(RX200Error, ValueError):
    """Inverse kinematics found no solution inside the joint limits (message gives the reason)."""


class CalibrationError(RX200Error, ValueError):
    """Camera calibration failed: too few views or tags, or a solution that does not fit (message says which)."""


#: Exit status of a command refused for a bad argument, file or place (argparse's own).
USAGE_EXIT = 2


def fail(prog: str, message: object) -> int:
    """Print ``prog: message`` as one line on stderr; returns USAGE_EXIT for ``return fail(...)`` in a main()."""
    import sys

    text = " ".join(line.strip() for line in str(message).splitlines() if line.strip())
    print(f"{prog}: {text}", file=sys.stderr)
    return USAGE_EXIT


def parse_config(prog: str, config_class, args=None, positional: str | None = None):
    """``draccus.parse`` whose type errors (``--episodes=abc``) and unreadable ``--config_path`` end the process
    with one line naming the flag and exit status 2, as argparse does for an unknown flag. ``positional`` names the
    flag that takes what a bare argument (``DIR`` rather than ``--flag=DIR``) was meant to be: it is named in the
    refusal."""
    import sys

    import draccus
    from draccus.utils import DecodingError, DraccusException

    args = sys.argv[1:] if args is None else list(args)
    bare = [a for i, a in enumerate(args)
            if not a.startswith("-") and (i == 0 or not args[i - 1].startswith("-") or "=" in args[i - 1])]
    if bare and positional:
        raise SystemExit(fail(prog, f"{' '.join(bare)}: arguments are flags only (--flag=value); give "
                                    f"{positional}={','.join(bare)}; see {prog} --help"))
    try:
        return draccus.parse(config_class, args=args, prog=prog)
    except DecodingError as exc:
        flag = ".".join(str(k) for k in exc.key_path)
        raise SystemExit(fail(prog, f"--{flag}: {exc.message}; see {prog} --help")) from None
    except (DraccusException, OSError, ValueError) as exc:
        raise SystemExit(fail(prog, f"{exc}; see {prog} --help")) from None


def check_writable(flag: str, path) -> None:
    """ConfigError unless ``path`` is a folder this process can write into or create (nothing is created)."""
    import os
    from pathlib import Path

    path = Path(path).expanduser().absolute()
    probe = path
    while not probe.exists():
        probe = probe.parent
    if probe != path and not probe.is_dir():
        raise ConfigError(f"{flag}={path}: cannot write under {probe}: a file, not a folder; choose another folder")
    if not probe.is_dir():
        raise ConfigError(f"{flag}={path}: is a file, not a folder; choose another folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag}={path}: cannot write under {probe} (permission denied); choose another folder")
