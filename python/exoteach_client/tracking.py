"""Loss accounting for the tracking stream: its ``seq`` is the control cycle, +1 per sample."""

from __future__ import annotations

__all__ = ["TrackingGaps"]


class TrackingGaps:
    """Counts the samples missing between consecutive received sequence numbers."""

    def __init__(self) -> None:
        self.received = 0
        self.missing = 0
        self.gaps: list[tuple[int, int]] = []  # (first missing seq, how many)
        self.last_seq = None

    def see(self, seq: int) -> None:
        """Accounts for a received sample."""
        if self.last_seq is not None and seq > self.last_seq + 1:
            lost = seq - self.last_seq - 1
            self.missing += lost
            self.gaps.append((self.last_seq + 1, lost))
        self.received += 1
        self.last_seq = seq

    def summary(self) -> str:
        """One line: received, missing and the first gaps."""
        text = f"{self.received} samples received, {self.missing} missing in {len(self.gaps)} gaps"
        if self.gaps:
            shown = ", ".join(f"{n} from seq {s}" for s, n in self.gaps[:5])
            text += f" ({shown}{', ...' if len(self.gaps) > 5 else ''})"
        return text
