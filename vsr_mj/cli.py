"""Shared command-line plumbing: turn config mistakes into one clear line and a non-zero exit."""

from __future__ import annotations

import contextlib
import sys

from vsr_mj.config import ConfigError

EXIT_CONFIG = 2  # a config or input mistake (Hydra's own composition errors exit 1)


@contextlib.contextmanager
def user_errors(prog: str):
    """Report a ConfigError or RecordError as `prog: error: ...` on stderr and exit with status 2.

    Anything else propagates with its traceback: it is a bug, not a mistake in the input.
    """
    from vsr_mj.records import RecordError

    try:
        yield
    except (ConfigError, RecordError) as e:
        print(f"{prog}: error: {e}", file=sys.stderr, flush=True)
        raise SystemExit(EXIT_CONFIG) from None
