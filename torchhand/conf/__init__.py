"""torchhand's Hydra configs, shipped in the package so that an installed torchhand (the
``torchhand-*`` commands) finds them as ``pkg://torchhand.conf``; in a clone ``conf/`` at the top
level is a link to this directory, which ``python -m recipes.*`` reads.

Examples:
    >>> (CONF_DIR / "config.yaml").is_file()
    True
"""

from pathlib import Path

#: the directory of the primary config (``config.yaml``) and its groups
CONF_DIR = Path(__file__).resolve().parent

__all__ = ["CONF_DIR"]
