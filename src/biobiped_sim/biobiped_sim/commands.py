"""Motor commands as the plant takes them: names to motor rows, one number per name, and the
errors that say what is wrong (the compiled check of modes and values is
:func:`biobiped_sim.kernel.apply_command`)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from biobiped_model.motor import IMPEDANCE, VOLTAGE, MotorCommand
from biobiped_sim.errors import SimError

#: The value arrays of a command, in the rows of :class:`biobiped_sim.kernel.Commands.values`.
FIELDS = MotorCommand.ARRAYS[1:]


class CommandError(SimError, ValueError):
    """A motor command is malformed (names, lengths, modes, non-finite values)."""


class CommandRows:
    """Motor names to the plant's motor rows, remembered for the few name lists a controller sends."""

    def __init__(self, motor_names: Sequence[str]):
        self._index = {n: i for i, n in enumerate(motor_names)}
        self._valid = ", ".join(motor_names)
        self._known: dict[tuple[str, ...], np.ndarray] = {}

    def rows(self, names: tuple[str, ...]) -> np.ndarray:
        rows = self._known.get(names)
        if rows is not None:
            return rows
        if len(set(names)) != len(names):
            raise CommandError(f"motor command names repeat a motor: {list(names)}")
        try:
            rows = np.array([self._index[n] for n in names], dtype=np.int64)
        except KeyError as err:
            raise CommandError(f"unknown motor {err.args[0]!r}; valid: {self._valid}") from None
        if len(self._known) < 64:
            self._known[names] = rows
        return rows


def value_block(mode, values, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The modes and the (6, n) float64 value block of a command for ``n`` motors.

    Raises:
        CommandError: a field does not hold one number per name.
    """
    mode = np.asarray(mode)
    if not (isinstance(values, np.ndarray) and values.dtype == np.float64 and values.shape == (len(FIELDS), n)):
        try:
            block = np.array(values, dtype=np.float64)
        except (TypeError, ValueError):                   # uneven lengths, or not numbers
            block = None
        if block is None or block.shape != (len(FIELDS), n):
            explain_shape(mode, values, n)
        values = block
    if mode.shape != (n,) or mode.dtype.kind not in "biu":
        explain_shape(mode, values, n)
    return mode, values


def explain_shape(mode, values, n: int) -> None:
    """Raises the :class:`CommandError` for command fields that are not one number per name."""
    values = list(values)
    if len(values) != len(FIELDS):
        raise CommandError(f"motor command has {len(values)} value arrays; it needs one each of "
                           f"{', '.join(FIELDS)}")
    for field, value in zip(MotorCommand.ARRAYS, [mode, *values], strict=True):
        try:
            value = np.asarray(value) if field == "mode" else np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise CommandError(f"motor command field '{field}' holds values that are not numbers") from None
        if value.shape != (n,):
            raise CommandError(f"motor command field '{field}' has {value.size} values for "
                               f"{n} motors; it must have one per name")
        if field == "mode" and value.dtype.kind not in "biu":
            raise CommandError(f"motor command field 'mode' holds {value.dtype} values, not integers")
    raise CommandError("motor command fields are not one number per name")   # not reached


def status_error(status: int, field: int, i: int, names: Sequence[str], mode, values) -> CommandError | None:
    """The error for :func:`biobiped_sim.kernel.apply_command`'s status (None when applied)."""
    if status == 1:
        return CommandError(f"motor {names[i]!r}: unknown mode {int(mode[i])}; "
                            f"valid: VOLTAGE={VOLTAGE}, IMPEDANCE={IMPEDANCE}")
    if status == 2:
        return CommandError(f"motor {names[i]!r}: field '{FIELDS[field]}' is "
                            f"{float(values[field, i])!r}; every value must be finite")
    return None
