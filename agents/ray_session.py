"""Connecting to Ray: an embedded local instance by default, an existing cluster given an address.

Used by sweeps (:mod:`linefollow_agents.sweep`) and mass evaluation
(:mod:`linefollow_agents.distributed`). Ray is the ``[sweep]`` extra; the core never imports it.

Addresses: ``None`` starts Ray in this process with the machine's cores and stops it at the end;
``auto`` joins the cluster started on this machine (``ray start --head``); ``ray://HOST:PORT``
connects through the Ray client (a remote head, port 10001 by default); ``HOST:PORT`` joins a
head's GCS directly. An unreachable address raises :class:`RayAddressError` naming it, before
any work is started. When Ray is already initialised (a notebook, the tests) the session uses
it and leaves it running.
"""

from __future__ import annotations

import logging
import re
import socket
from collections.abc import Iterator
from contextlib import contextmanager

#: Seconds to wait for a TCP connection to a ``ray://`` or ``HOST:PORT`` address before calling it unreachable.
CONNECT_TIMEOUT_S = 5.0
_HOST_PORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]+|\[[0-9A-Fa-f:]+\]):(?P<port>\d{1,5})$")


class RayAddressError(ValueError):
    """A Ray address that is malformed or cannot be reached."""


class RayMissingError(ImportError):
    """Ray is not installed (the ``[sweep]`` extra)."""


def require_ray() -> None:
    """Raise :class:`RayMissingError` with the install line when Ray is missing."""
    try:
        import ray.tune  # noqa: F401
    except ImportError as exc:
        raise RayMissingError(f"Ray is not installed ({exc}): pip install -c constraints.txt -e '.[sweep]'") from None


def _host_port(address: str, text: str) -> tuple[str, int]:
    match = _HOST_PORT.match(text)
    if match is None or not 0 < int(match["port"]) < 65536:
        raise RayAddressError(f"--address {address!r} is invalid: expected auto, ray://HOST:PORT or HOST:PORT")
    return match["host"].strip("[]"), int(match["port"])


def check_address(address: str | None) -> None:
    """Raise :class:`RayAddressError` if ``address`` is malformed or nothing listens there.

    ``auto`` is checked on connecting (Ray finds the local head itself)."""
    if address is None or address == "auto":
        return
    host, port = _host_port(address, address.removeprefix("ray://"))
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise RayAddressError(f"cannot reach Ray at {address!r}: {exc.strerror or exc}") from None


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[None]:
    """Ray for the block: an existing instance, the cluster at ``address``, or a local one (``num_cpus``: all)."""
    require_ray()
    import ray

    if ray.is_initialized():
        yield
        return
    check_address(address)
    kwargs = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING}
    try:
        if address is None:
            ray.init(num_cpus=num_cpus, **kwargs)
        elif address.startswith("ray://"):
            ray.init(address, logging_level=logging.WARNING)
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise RayAddressError(f"cannot connect to Ray at {address!r}: {str(exc).splitlines()[0]}") from None
    try:
        yield
    finally:
        ray.shutdown()


def cluster_cpus() -> float:
    """CPUs of the connected Ray cluster."""
    import ray

    return float(ray.cluster_resources().get("CPU", 0.0))


__all__ = ["RayAddressError", "RayMissingError", "check_address", "cluster_cpus", "ray_session", "require_ray"]
