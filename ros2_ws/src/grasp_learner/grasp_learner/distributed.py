"""Data-parallel learners: several processes that average their gradients with torch.distributed.

Each learner process (a *rank*) drives its own environments, keeps its own replay buffer and
computes gradients on its own batches; the ranks then average those gradients (one all-reduce
per network and step) and the normaliser statistics (one all-reduce per update of them), so all
ranks hold identical networks throughout, exactly like the MPI workers of Plappert et al.
(2018). With equal batch sizes, an averaged step is the step a single learner would take on the
ranks' batches put together.

The gloo backend runs over TCP. It binds the interface that the host's name resolves to unless
``GLOO_SOCKET_IFNAME`` says otherwise, so :func:`init` pins it to the loopback interface whenever
the rendezvous address is a loopback one: learners on one machine never open a socket that the
network can reach.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import socket
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.distributed as dist

DEFAULT_TIMEOUT_S = 120.0
"""How long a collective waits for the other ranks before failing (a dead rank then shows up as
an error rather than a hang)."""


class DistributedError(RuntimeError):
    """The process group could not be formed or a peer rank is gone."""


@dataclass(frozen=True)
class DataParallel:
    """This process's place among ``world_size`` data-parallel learners.

    Build it with :func:`init`. All collectives are blocking and must be called by every rank
    in the same order.

    Attributes:
        rank: This process's index, 0 .. world_size - 1. Rank 0 writes the run's logs.
        world_size: Number of learner processes.
    """

    rank: int
    world_size: int
    _listener: socket.socket | None = field(default=None, repr=False, compare=False)

    @property
    def is_main(self) -> bool:
        """Whether this is rank 0, the one that logs and writes the run's shared files."""
        return self.rank == 0

    def broadcast_parameters(self, modules: Iterable[torch.nn.Module]) -> None:
        """Overwrites every rank's parameters and buffers with rank 0's."""
        for module in modules:
            for tensor in [*module.parameters(), *module.buffers()]:
                dist.broadcast(tensor.data, src=0)

    def average_gradients(self, parameters: Iterable[torch.nn.Parameter]) -> None:
        """Replaces each parameter's gradient with its mean over the ranks.

        The gradients travel as one flat buffer: one all-reduce per call instead of one per
        tensor, which matters for networks of a few small layers.
        """
        grads = [param.grad for param in parameters if param.grad is not None]
        if not grads:
            return
        flat = torch.cat([grad.reshape(-1) for grad in grads])
        dist.all_reduce(flat, op=dist.ReduceOp.SUM)
        flat /= self.world_size
        offset = 0
        for grad in grads:
            count = grad.numel()
            grad.copy_(flat[offset : offset + count].view_as(grad))
            offset += count

    def sum_arrays(self, array: np.ndarray) -> np.ndarray:
        """Element-wise sum of a float64 array over the ranks."""
        tensor = torch.from_numpy(np.ascontiguousarray(array, dtype=np.float64))
        dist.all_reduce(tensor, op=dist.ReduceOp.SUM)
        return tensor.numpy()

    def mean(self, value: float) -> float:
        """Mean of a scalar over the ranks."""
        return float(self.sum_arrays(np.array([value]))[0] / self.world_size)

    def any(self, flag: bool) -> bool:
        """Whether any rank passed True (e.g. a stop request)."""
        return bool(self.sum_arrays(np.array([float(flag)]))[0] > 0)

    def broadcast_object(self, value: object) -> object:
        """Rank 0's ``value`` on every rank (a picklable object such as a path string)."""
        holder = [value]
        dist.broadcast_object_list(holder, src=0)
        return holder[0]

    def close(self) -> None:
        """Leaves the process group."""
        if dist.is_initialized():
            dist.destroy_process_group()
        if self._listener is not None:
            self._listener.close()


def init(
    rank: int,
    world_size: int,
    master_addr: str = "127.0.0.1",
    master_port: int = 29500,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> DataParallel:
    """Joins (or, at rank 0, opens) the gloo process group of ``world_size`` learners.

    Args:
        rank: This process's rank.
        world_size: Number of learner processes.
        master_addr: Address where rank 0 listens for the others.
        master_port: Port of that rendezvous.
        timeout_s: How long to wait for the other ranks, at start-up and in each collective.

    Returns:
        The handle for the collectives.

    Raises:
        ValueError: If rank or world_size are out of range.
        DistributedError: If the group cannot be formed in time.
    """
    if world_size < 1:
        raise ValueError(f"world_size must be at least 1, got {world_size}")
    if not 0 <= rank < world_size:
        raise ValueError(f"rank must lie in [0, {world_size - 1}], got {rank}")
    if _is_loopback(master_addr):
        os.environ.setdefault("GLOO_SOCKET_IFNAME", "lo")
    timeout = datetime.timedelta(seconds=timeout_s)
    listener = None
    try:
        if rank == 0:
            # The rendezvous store's own server listens on every interface; handing it a
            # socket bound to master_addr keeps it where it was asked to be.
            listener = socket.create_server((master_addr, master_port), backlog=world_size)
            store = dist.TCPStore(
                master_addr, master_port, world_size, True, timeout,
                master_listen_fd=listener.fileno(),
            )  # fmt: skip
        else:
            store = dist.TCPStore(master_addr, master_port, world_size, False, timeout)
        dist.init_process_group(
            "gloo", store=store, rank=rank, world_size=world_size, timeout=timeout
        )
    except (OSError, RuntimeError, ValueError) as error:
        raise DistributedError(
            f"rank {rank} of {world_size} could not join the learners at "
            f"{master_addr}:{master_port}: {error}"
        ) from error
    return DataParallel(rank, world_size, listener)


def _is_loopback(address: str) -> bool:
    if address == "localhost":
        return True
    try:
        return ipaddress.ip_address(address).is_loopback
    except ValueError:
        return False
