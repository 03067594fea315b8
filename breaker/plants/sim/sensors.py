"""The simulated sensors: what a controller sees of the simulator, once per control period.

Joint angles quantised to the encoder resolution; chamber pressures with a fixed seeded offset
per sensor and seeded white noise (or the truth itself with ``SimConfig.ideal_sensors``). The
hydraulic unit's transducers (pump line, hammer inlet: the same noise as the chambers', drawn
from a generator of their own so that the chambers' noise does not change with them) and the oil
temperature report :mod:`~breaker.plants.sim.thermal`'s model.
"""

from __future__ import annotations

import numpy as np

from breaker.plants.sim.config import SimConfig
from breaker.signals import SensorSample


class Sensors:
    """Encoders and pressure transducers.

    Args:
        config: Simulator settings (resolution, noise, offsets).
        rng: The simulator's generator; the offsets are drawn now, the noise per sample.
        spool_names: The actuator names (the ``spool_<name>`` extras).
        supply_pressure: Reported supply pressure where :meth:`sample` is given none (Pa).
        tank_pressure: Reported tank pressure (Pa).
    """

    def __init__(
        self, config: SimConfig, rng: np.random.Generator, spool_names: list[str],
        supply_pressure: float, tank_pressure: float,
    ):
        self.config = config
        self._rng = rng
        self._m = m = len(spool_names)
        self._offset = rng.normal(0.0, config.pressure_offset, 2 * m) if config.pressure_offset > 0 else np.zeros(2 * m)
        self._keys = [f"spool_{name}" for name in spool_names]
        self._ps = supply_pressure
        self._ideal = bool(config.ideal_sensors)
        self._res = config.encoder_resolution
        self._sigma = config.pressure_noise
        self._pt = tank_pressure
        seq = getattr(rng.bit_generator, "seed_seq", None)
        # spawning leaves the simulator's own stream untouched
        self._aux = np.random.default_rng(seq.spawn(1)[0] if isinstance(seq, np.random.SeedSequence) else 0)

    def sample(
        self, t: float, q: np.ndarray, p: np.ndarray, spool: np.ndarray, hammer_on: bool, fault: str | None,
        hydraulic: tuple[float, float, float] | None = None,
    ) -> SensorSample:
        """The sample at time ``t`` (s) of the true joints ``q`` (rad), pressures ``p`` (Pa, A
        chambers then B) and spool positions; ``hydraulic``: the true pump line and hammer inlet
        pressures (Pa) and oil temperature (K)."""
        m = self._m
        if self._ideal:
            qs = q.copy()
            ps = p.copy()
        else:
            res = self._res
            if res > 0:  # np.rint(q / res) * res, in place (np.round at 0 decimals, without its wrapper)
                qs = q / res
                np.rint(qs, out=qs)
                qs *= res
            else:
                qs = q.copy()
            ps = p + self._offset
            if self._sigma > 0:
                ps += self._rng.normal(0.0, self._sigma, 2 * m)
        if hydraulic is None:
            extra = {"supply_pressure_pa": self._ps, "tank_pressure_pa": self._pt}
        else:
            supply, hammer, temperature = hydraulic
            tank = self._pt
            if not self._ideal and self._sigma > 0:
                ns, nt, nh = self._aux.normal(0.0, self._sigma, 3).tolist()
                supply, tank, hammer = supply + ns, tank + nt, hammer + nh
            extra = {"supply_pressure_pa": float(supply), "tank_pressure_pa": float(tank),
                     "hammer_pressure_pa": float(hammer), "oil_temperature_k": float(temperature)}
        extra.update(zip(self._keys, spool.tolist(), strict=True))
        # p1, p2: views of the sample's own pressure array (fresh each sample)
        return SensorSample(time=t, q=qs, p1=ps[:m], p2=ps[m:], hammer_on=hammer_on, fault=fault, extra=extra)
