"""``make_untrusted_subscriber``: an LcmSubscriberSystem that survives bytes that do not decode.

Drake's ``LcmSubscriberSystem.Make`` decodes every message with the type's ``decode``; bytes that
are not a message of that type (a truncated packet, another program on the channel) raise out of
``Simulator.AdvanceTo``.  ``TolerantSerializer`` catches that and stores a *malformed*
marker message instead: one that the receivers (``LcmImageReceiver``, ``LcmSignalToVector``) see
as new and reject, so the undecodable packet is dropped and counted like any other bad message.

Markers: an ``lcmt_image`` with width = height = -1 and ``header.seq`` = -k; an
``lcmt_drake_signal`` with dim = -1 and ``timestamp`` = -k, for the k-th undecodable packet (the
count makes each one distinct; it is a label, not state of the diagram).
"""

from __future__ import annotations

from drake import lcmt_drake_signal, lcmt_image
from pydrake.lcm import DrakeLcmInterface
from pydrake.systems.lcm import LcmSubscriberSystem, PySerializer


def malformed_marker(lcm_type, k: int):
    """The marker message of the k-th (k >= 1) undecodable packet of ``lcm_type``."""
    if lcm_type is lcmt_image:
        message = lcmt_image()
        message.width = message.height = -1
        message.header.seq = -int(k)
        message.header.utime = -int(k)
        message.header.frame_name = "<undecodable>"
        return message
    if lcm_type is lcmt_drake_signal:
        message = lcmt_drake_signal()
        message.dim = -1
        message.timestamp = -int(k)
        return message
    raise ValueError(f"lcm_type: no malformed marker for {lcm_type.__name__}")


class TolerantSerializer(PySerializer):
    """``PySerializer`` whose ``Deserialize`` stores ``malformed_marker`` for undecodable bytes."""

    def __init__(self, lcm_type):
        malformed_marker(lcm_type, 1)  # only types with a marker
        super().__init__(lcm_type)
        self._undecodable = 0

    def Deserialize(self, buffer, abstract_value):
        try:
            message = self._lcm_type.decode(buffer)
        except Exception:  # noqa: BLE001 - any failure to decode is a bad packet, never a crash
            self._undecodable += 1
            message = malformed_marker(self._lcm_type, self._undecodable)
        abstract_value.set_value(message)


def make_untrusted_subscriber(
    channel: str, lcm_type, lcm: DrakeLcmInterface
) -> LcmSubscriberSystem:
    """An LcmSubscriberSystem of ``lcm_type`` (lcmt_image or lcmt_drake_signal) on ``channel``."""
    return LcmSubscriberSystem(channel, TolerantSerializer(lcm_type), lcm)
