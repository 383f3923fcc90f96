"""The crossings between the host and the environment's device on the step path, in one place.

The environment's state lives on the simulation's device (``env.device``); its random draws are made on the host
(one CPU generator, so that a seed gives the same resets, commands, designs and pushes on every backend and
device; the observation noise is torch's, drawn on the device) and its bookkeeping
(which robots to reset, curricula, episode counters) runs on the host. Two functions carry data across:

- :func:`to_host` is **the** host synchronisation of a policy step: the host waits for the device to finish what
  was queued and gets one packed tensor back. Everything the host needs from a step goes through one call.
- :func:`to_device` sends host tensors to the device without waiting: through pinned memory and an asynchronous
  copy on a CUDA device (the caching host allocator keeps the staging memory until the copy has run), as is on
  the CPU.

On a CPU device both are free (no copy is made). :class:`Rows` carries a set of environment ids on both sides.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

HOST = torch.device("cpu")
"""Where the host's tensors live: named explicitly wherever the step path makes one, so that nothing depends on
torch's default device."""


def to_host(packed: torch.Tensor) -> torch.Tensor:
    """``packed`` on the host: the one place a policy step waits for the device (a no-op on the CPU)."""
    return packed.cpu()


def to_device(host: torch.Tensor, device: torch.device) -> torch.Tensor:
    """A host tensor on ``device``, sent without a host synchronisation (returned as is on the CPU)."""
    if device.type == "cpu":
        return host
    return host.pin_memory().to(device, non_blocking=True)


@dataclass(frozen=True)
class Rows:
    """Environment ids on the host (for host draws and bookkeeping) and on the device (for indexing state)."""

    host: torch.Tensor
    dev: torch.Tensor

    @classmethod
    def of(cls, ids: torch.Tensor, device: torch.device) -> Rows:
        """Rows from ids on either side (ids on the device are brought to the host: a synchronisation, for
        callers outside the step path)."""
        host = ids.to(dtype=torch.long).cpu() if ids.device.type != "cpu" else ids.to(dtype=torch.long)
        return cls(host, to_device(host, device))

    @property
    def n(self) -> int:
        return int(self.host.shape[0])
