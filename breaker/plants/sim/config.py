"""Settings of the simulator that are not properties of the boom (those live in its URDF)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from breaker.errors import InvalidParameter


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings: integration, switches for validation, environment and sensors.

    Attributes:
        physics_step: Fixed integration step (s); the control period must be a whole multiple.
        friction: Model seal and motor friction.
        leakage: Model internal leakage.
        gravity: Apply gravity (the model's gravity vector).
        orifice_smoothing: Pressure drop below which orifice flow turns linear in the drop
            (Pa), for a smooth flow at zero drop.
        relief_override: Pressure rise above the relief setting at which a relief (or
            anti-cavitation) valve passes the pump flow (Pa).
        end_stop_stiffness: Cylinder end-stop stiffness (N/m).
        end_stop_damping: Cylinder end-stop damping while in the stop (N s/m).
        motor_stop_stiffness: End-stop stiffness of motor-driven joints, on the motor shaft
            (N m/rad).
        motor_stop_damping: Their damping (N m s/rad of shaft).
        grid: Whether the grid top exists (off for pure hydraulic tests).
        grid_top_z: Height of the grid top in the base frame (m): the site's
            ``grid.top_z_m`` (:attr:`breaker.model.site.Site.grid_top_z_m`).
        grid_stiffness: Stiffness of the grid top (N/m).
        grid_damping: Its damping (N s/m).
        impact_separation: Height above the grid the tool tip must regain before a new touch
            counts as another grid impact (m); bounces within it are one impact.
        ideal_sensors: Report true joint angles and pressures (no quantisation, noise, offset).
        encoder_resolution: Joint encoder resolution (rad per count).
        pressure_noise: Standard deviation of the pressure sensor noise (Pa).
        pressure_offset: Standard deviation of the fixed pressure sensor offsets (Pa).
        hold_low_pressure: Pressure of the low side when the initial pressures are the static
            hold (Pa); None takes the tank pressure.
        fast_path: Use the scalar step with the implicit term as ABA armature where the
            actuator Jacobian is diagonal; False forces the general matrix step (a cross-check).
        valve_shape: Apply the URDF's per-direction flow gains and metering notches (False:
            one linear law beyond the overlap, gain 1).
        hoses: Apply the URDF's hose compliances (False: rigid lines, the dead volumes only).
        backlash: Apply the URDF's gear backlash (False: rigid gears).
        command_delay: Apply the URDF's command-path delay (False: commands act at once).
        counterbalance: Apply the URDF's counterbalance valves (False: the loaded ports drain
            through the main spool alone).
    """

    physics_step: float = 0.0025
    friction: bool = True
    leakage: bool = True
    gravity: bool = True
    orifice_smoothing: float = 1.0e5
    relief_override: float = 1.0e6
    end_stop_stiffness: float = 1.0e9
    end_stop_damping: float = 1.0e7
    motor_stop_stiffness: float = 1.0e6
    motor_stop_damping: float = 1.0e4
    grid: bool = True
    grid_top_z: float = 0.0
    grid_stiffness: float = 1.0e8
    grid_damping: float = 1.0e6
    impact_separation: float = 0.005
    ideal_sensors: bool = False
    encoder_resolution: float = 2.0 * math.pi / 2**16
    pressure_noise: float = 0.3e5
    pressure_offset: float = 0.2e5
    hold_low_pressure: float | None = None
    fast_path: bool = True
    valve_shape: bool = True
    hoses: bool = True
    backlash: bool = True
    command_delay: bool = True
    counterbalance: bool = True

    def __post_init__(self) -> None:
        positive = (
            "physics_step", "orifice_smoothing", "relief_override", "end_stop_stiffness",
            "motor_stop_stiffness", "grid_stiffness",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise InvalidParameter(f"SimConfig.{name}", value, "a finite number > 0")
        non_negative = (
            "end_stop_damping", "motor_stop_damping", "grid_damping", "impact_separation", "encoder_resolution",
            "pressure_noise", "pressure_offset",
        )
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise InvalidParameter(f"SimConfig.{name}", value, "a finite number >= 0")
        if not (isinstance(self.grid_top_z, int | float) and math.isfinite(self.grid_top_z)):
            raise InvalidParameter("SimConfig.grid_top_z", self.grid_top_z, "a finite height (m)")
        if self.hold_low_pressure is not None and not self.hold_low_pressure >= 0.0:
            raise InvalidParameter("SimConfig.hold_low_pressure", self.hold_low_pressure, "None or >= 0 (Pa)")
