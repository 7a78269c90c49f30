"""Orders from the workstation to the jacks (RR-1003 §2.3, §4.5).

An order goes through, in this order:

1. **saturation** to the jacks' speed (``legs.max_speed``, 2 cm/s) or the
   stroke, flagged;
2. **quantisation**: with ``quantize_velocity``, velocity orders are sent as
   integers of the velocity DAC, ``legs.velocity_unit`` (§2.3: "transmises
   sous format entier", ``legs.velocity_units``), or of the coarser
   ``velocity_unit`` when it is given; with ``quantize_lengths``,
   position orders are sent as potentiometer counts (``legs.length_counts``:
   the robot controller servoes on its own counts);
3. the **link**: it arrives ``link_latency`` later;
4. the robot controller's **queue**: orders pile up and are taken one per
   ``queue_service_period`` ("empilage des ordres", §2.3), so a burst of
   orders executes late and in order; an order that arrives at a full queue
   is lost. The link's latency is constant and the queue's service regular,
   so an order's fate is known when it is sent: :meth:`OrderPipeline.velocity`
   and :meth:`OrderPipeline.position` return it in ``CommandStatus.dropped``,
   and :attr:`OrderPipeline.dropped` counts the lost orders;
5. the active order drives each jack through a **pure delay** per leg
   (§4.5's leg 6);
6. the jack speed is saturated again (the servo's own limit) before the
   physics, whatever the order.

Velocity orders set the jack speeds; position orders are tracked by the
controller's proportional joint servo, u = K·(ρ_order − ρ), saturated.

Time is counted in physics steps (integers), so event order is exact.
"""

from __future__ import annotations

import collections
import dataclasses
from typing import Any

import numpy as np

from .._checks import as_array
from ..geometry import Geometry
from .interface import CommandStatus
from .params import EmulatorParams

__all__ = ["OrderPipeline"]


@dataclasses.dataclass(frozen=True)
class _Order:
    kind: str  # "velocity" | "position"
    value: np.ndarray


class OrderPipeline:
    """Saturation, quantisation, link, queue and delays of the jack orders."""

    def __init__(self, params: EmulatorParams, geometry: Geometry) -> None:
        self.params = params
        self.geometry = geometry
        dt = params.physics_dt
        self.latency_steps = round(params.link_latency / dt)
        self.service_steps = round(params.queue_service_period / dt)
        self.delay_steps = np.rint(np.asarray(params.leg_delays) / dt).astype(int)
        self.legs = geometry.legs
        self.max_speed = geometry.legs.max_speed
        self.reset()

    def reset(self) -> None:
        """Forget every order in flight; the jacks stop."""
        self.in_flight: collections.deque[tuple[int, _Order]] = collections.deque()
        self.queue: collections.deque[_Order] = collections.deque()
        self.next_service = 0
        self.active: _Order = _Order("velocity", np.zeros(6))
        depth = int(self.delay_steps.max()) + 1
        self.history = np.zeros((depth, 6))  # ring buffer of servo speeds
        self.cursor = 0
        self.dropped = 0
        self.served: list[tuple[int, _Order]] = []  # (step, order) log, for tests
        # The queue as the accepted orders will find it on arrival: its length
        # after the arrivals so far, its next service step, and the first step
        # whose service is not yet accounted for.
        self._q_len = 0
        self._q_next = 0
        self._q_from = 0

    # -- the workstation side ---------------------------------------------

    def velocity(self, rho_dot: Any, step: int) -> CommandStatus:
        """Send a velocity order [m/s] at physics step ``step``."""
        v = as_array(rho_dot, "rho_dot", (6,))
        unit = self.params.velocity_unit
        if self.params.quantize_velocity and unit is not None:
            vmax = self.max_speed
            saturated = np.abs(v) > vmax
            sent = np.clip(np.rint(v / unit) * unit, -vmax, vmax)
        elif self.params.quantize_velocity:
            units, saturated = self.legs.velocity_units(v)
            sent = self.legs.velocity_from_units(units)
        else:
            vmax = self.max_speed
            saturated = np.abs(v) > vmax
            sent = np.clip(v, -vmax, vmax)
        return self._send(_Order("velocity", sent), v, saturated, step)

    def position(self, rho: Any, step: int) -> CommandStatus:
        """Send a position order [m] at physics step ``step``.

        The order is saturated to the stroke; with ``quantize_lengths`` it is
        sent as potentiometer counts, the counts the robot controller servoes
        on: the order is then ``legs.lengths_from_counts(legs.length_counts(ρ))``,
        as over the wire protocol, where position orders are counts."""
        r = as_array(rho, "rho", (6,))
        lo, hi = self.geometry.stroke
        saturated = (r < lo) | (r > hi)
        if self.params.quantize_lengths:
            sent = self.legs.lengths_from_counts(self.legs.length_counts(r))
        else:
            sent = np.clip(r, lo, hi)
        return self._send(_Order("position", sent), r, saturated, step)

    def _send(self, order: _Order, requested: np.ndarray, saturated: np.ndarray,
              step: int) -> CommandStatus:
        arrival = step + self.latency_steps
        dropped = self._finds_queue_full(arrival)
        if dropped:
            self.dropped += 1
        else:
            self.in_flight.append((arrival, order))
        return CommandStatus(t=step * self.params.physics_dt, kind=order.kind,
                             requested=requested.copy(), sent=order.value.copy(),
                             saturated=saturated, dropped=dropped)

    def _finds_queue_full(self, arrival: int) -> bool:
        """Whether an order arriving at step ``arrival`` will find the queue
        full, given the orders already accepted (they all arrive no later).

        Replays :meth:`jack_speeds`' queue in closed form: at each step the
        arrivals enter first, then one order is served if the queue is not
        empty and the service period has elapsed since the last service.
        """
        service = self.service_steps
        if service == 0:
            return False  # executed on arrival
        if arrival > self._q_from:
            first = max(self._q_next, self._q_from)  # services in [q_from, arrival)
            if self._q_len and first < arrival:
                n = min(self._q_len, (arrival - 1 - first) // service + 1)
                self._q_len -= n
                self._q_next = first + n * service
            self._q_from = arrival
        if self._q_len >= self.params.queue_capacity:
            return True
        self._q_len += 1
        return False

    # -- the robot side, once per physics step ----------------------------

    def jack_speeds(self, step: int, leg_lengths: np.ndarray) -> np.ndarray:
        """Executed jack speeds [m/s] over physics step ``step``."""
        in_flight = self.in_flight
        while in_flight and in_flight[0][0] <= step:
            order = in_flight.popleft()[1]
            if self.service_steps == 0:
                self._activate(order, step)
            elif len(self.queue) < self.params.queue_capacity:
                self.queue.append(order)
            else:  # pragma: no cover - _finds_queue_full already refused it
                self.dropped += 1
        if self.queue and step >= self.next_service:
            self._activate(self.queue.popleft(), step)
            self.next_service = step + self.service_steps
        active = self.active
        if active.kind == "velocity":
            servo = active.value  # saturated when it was sent
        else:
            servo = np.clip(self.params.position_gain * (active.value - leg_lengths),
                            -self.max_speed, self.max_speed)
        if self.history.shape[0] > 1:
            depth = self.history.shape[0]
            self.cursor = (self.cursor + 1) % depth
            self.history[self.cursor] = servo
            servo = self.history[(self.cursor - self.delay_steps) % depth, np.arange(6)]
        # Orders are saturated when sent and the position servo is clipped
        # above; the servo's own limit is enforced again here, whatever
        # reaches it (§2.3: the jacks never exceed legs.max_speed).
        vmax = self.max_speed
        return np.clip(servo, -vmax, vmax)

    def _activate(self, order: _Order, step: int) -> None:
        self.active = order
        self.served.append((step, order))
        if len(self.served) > 1000:
            del self.served[:500]

    @property
    def queue_length(self) -> int:
        """Orders waiting in the robot controller's queue."""
        return len(self.queue)
