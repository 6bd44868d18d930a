"""Value types for the command line's arguments, shared by every command that takes them."""

from __future__ import annotations

import argparse

# --method and --seed read the same in every command that suggests a pose.
METHOD_HELP = "fast (default: the nonlinear program, IPOPT) or paper (the paper's CMA-ES, hundreds of times slower)"
SEED_HELP = "random seed (results are deterministic for a seed)"


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def host_port(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (``[::1]:7007`` for IPv6) -> (host, port)."""
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT (e.g. 127.0.0.1:7007), got {text!r}")
    return host, int(port)
