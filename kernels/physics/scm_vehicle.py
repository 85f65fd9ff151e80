"""The two-axle vehicle on SCM's nodes (docs/model.md §8.5), time-stepped, written once against ``ops``: where each
wheel centre is and how fast it moves, and one semi-implicit Euler step of the body under the wheels' soil forces.

Frame: the slope's (x along the terrain, uphill for a slope > 0; z along its normal), as the soil grid's; gravity
(g_x, g_z) = g (-sin beta, -cos beta). The model is planar, one wheel track: a body of mass m (the vehicle's per
track, W / (wheels per axle g)) and pitch inertia I about G, the front and rear wheel centres fixed to it, G moving
along x at the constant speed V (as Chrono's rig: the force holding it to V is the drawbar pull, applied at the
hitch F as Muro's T), free along z and in pitch. A wheel spins at the speed its slip sets (driven or braked: its
motor takes the soil's moment about its centre and passes it to the body), or freely (towed: I_w d omega / dt = M).

Signs: the pitch theta positive nose up (counter-clockwise seen with x right, z up; Muro's theta_t); a wheel's
spin omega about +y, positive rolling forward; ``moment_y`` the soil's moment on a wheel about +y (``scm_node``).
A point r from G on the body (r = a_along a + a_up u, a = (cos theta, sin theta), u = (-sin theta, cos theta))
moves at v_G + theta' (-r_z, r_x).
"""

import types

# the body's state, a row a world (host: arrays over the worlds)
BODY_FIELDS = ("x", "z", "pitch", "velocity_z", "pitch_rate", "omega_front", "omega_rear")
BODY_X, BODY_Z, BODY_PITCH, BODY_VZ, BODY_PITCH_RATE, BODY_OMEGA_FRONT, BODY_OMEGA_REAR = range(len(BODY_FIELDS))
# one body step's outputs beside its new state: the drawbar pull (the force along x holding G to V, at F) [N]
STEP_FIELDS = (*BODY_FIELDS, "pull")


def make_scm_vehicle(ops) -> types.SimpleNamespace:
    """The vehicle's kinematics and body step compiled for ``ops``."""
    Centre = ops.vector_type(4)
    Step = ops.vector_type(len(STEP_FIELDS))

    @ops.func
    def body_offset(pitch: float, along: float, up: float):
        """A body point's offset from G [m]: ``along`` the axle line's direction and ``up`` its normal."""
        c = ops.cos(pitch)
        s = ops.sin(pitch)
        return along * c - up * s, along * s + up * c

    @ops.func
    def wheel_centre(x: float, z: float, pitch: float, velocity_z: float, pitch_rate: float, speed: float,
                     along: float, up: float):
        """A wheel centre fixed to the body at (along, up) from G: its position (x, z) and velocity (v_x, v_z). Its
        v_x is G's V: the pitch rate's share -theta' r_z (~1e-4 m/s in steady rolling) is left out, as is its share
        of a driven wheel's spin (the motor holds the wheel's own), since fed into the sliding of nodes that barely
        slide (zero slip) it flips their shear from step to step and drives a period-2 pitch chatter."""
        rx, rz = body_offset(pitch, along, up)
        return Centre(x + rx, z + rz, speed, velocity_z + pitch_rate * rx)

    @ops.func
    def body_step(
        # Model: the body (mass [kg], pitch inertia [kg m^2], the towed wheels' spin inertia [kg m^2]), gravity in
        # the slope's frame [m/s^2], the front and rear centres' and the hitch's offsets from G [m], which wheels are
        # towed (1) or spun at their slip (0), the time step [s], G's speed [m/s] and its x at the start [m]
        mass: float, pitch_inertia: float, wheel_inertia: float, gravity_x: float, gravity_z: float,
        front_along: float, front_up: float, rear_along: float, rear_up: float, hitch_along: float, hitch_up: float,
        front_towed: float, rear_towed: float, dt: float, speed: float, x_start: float,
        # State in (the steps taken with this one: G's x is x_start + V dt steps, never summed step by step)
        steps: float, z: float, pitch: float, velocity_z: float, pitch_rate: float, omega_front: float,
        omega_rear: float,
        # The soil's forces on each wheel (per wheel of the track) and its moment about the wheel's centre (+y)
        front_fx: float, front_fz: float, front_my: float, rear_fx: float, rear_fz: float, rear_my: float,
    ):
        """One semi-implicit Euler step of the body (``STEP_FIELDS``): G's heave under the wheels' normal forces
        and gravity, its pitch under their moments about G, the pull at the hitch (what holds G to V) and the
        driven wheels' soil moments (through their motors), a towed wheel's spin under its own soil moment."""
        fx, fz = front_fx + rear_fx, front_fz + rear_fz
        pull = -(fx + mass * gravity_x)  # the force along x at F that keeps G at V
        frx, frz = body_offset(pitch, front_along, front_up)
        rrx, rrz = body_offset(pitch, rear_along, rear_up)
        hrx, hrz = body_offset(pitch, hitch_along, hitch_up)
        moment = (frx * front_fz - frz * front_fx) + (rrx * rear_fz - rrz * rear_fx) - hrz * pull \
            - (1.0 - front_towed) * front_my - (1.0 - rear_towed) * rear_my  # counter-clockwise about G
        new_velocity_z = velocity_z + dt * (fz / mass + gravity_z)
        new_pitch_rate = pitch_rate + dt * moment / pitch_inertia
        new_omega_front = omega_front + front_towed * dt * front_my / wheel_inertia
        new_omega_rear = omega_rear + rear_towed * dt * rear_my / wheel_inertia
        return Step(x_start + speed * dt * steps, z + dt * new_velocity_z, pitch + dt * new_pitch_rate, new_velocity_z,
                    new_pitch_rate, new_omega_front, new_omega_rear, pull)

    return types.SimpleNamespace(body_offset=body_offset, wheel_centre=wheel_centre, body_step=body_step)


__all__ = ["make_scm_vehicle", "BODY_FIELDS", "STEP_FIELDS"]
