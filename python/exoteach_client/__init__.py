"""exoteach_client: talk to a running ``exoteachd`` from Python over iceoryx2.

Read the status, stream the tracking samples, upload demonstrations (numpy arrays or CSV),
train and play skills. Built on PyPI's official ``iceoryx2`` bindings and ``exoteach_types``,
the ctypes mirror of the wire contract that lives with the Rust crate ``shared-types``.
"""

from .client import Client, ExoteachError, NoDaemon, Refused, SkillInfo, Status, monotonic_ns
from .demo import Demo, DemoError
from .tracking import TrackingGaps

__all__ = ["Client", "Demo", "DemoError", "ExoteachError", "NoDaemon", "Refused", "SkillInfo",
           "Status", "TrackingGaps", "monotonic_ns"]
