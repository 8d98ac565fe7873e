"""The integrators: leapfrog (KDK), explicit Euler and Yoshida's 4th-order
composition. Each advances a State by dt under a System (the scene's effects) and
returns the index of the first particle whose position, velocity or acceleration is no
longer finite (-1 when all are): the watchdog's check, made in the step's last pass.

A kick over a time t is v <- decay v + weight a with (decay, weight) =
system.kick_weights(t): the exact solution of v' = a - nu v at fixed a (damping's law;
v + t a without drag). On entry and on exit state.a holds the acceleration at
state.x, drag excluded.
"""

from math import exp

from toystar.integrators.passes import kick, kick_drift


def _kdk(state, system, dt, weights, saved=None):
    """One kick-drift-kick step: kick dt/2 and drift dt (one pass), the accelerations
    at the new positions, kick dt/2 (one pass, with the check)."""
    decay, weight = weights
    kick_drift(state, 0.0, decay, weight, dt, saved)
    system.accelerate(state)
    return kick(state, decay, weight)


def leapfrog(state, system, dt, saved=None):
    """Kick-drift-kick leapfrog, 2nd order and symplectic (conformally symplectic with
    drag), with damped kicks of dt/2 around the drift."""
    return _kdk(state, system, dt, system.kick_weights(0.5 * dt), saved)


def euler(state, system, dt, saved=None):
    """Explicit Euler, 1st order: x += dt v_n, then the damped kick with a(x_n)."""
    decay, weight = system.kick_weights(dt)
    kick_drift(state, dt, decay, weight, 0.0, saved)
    system.accelerate(state)
    return kick(state, 1.0, 0.0)  # no kick: the check


_W1 = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
_W0 = 1.0 - 2.0 * _W1


def yoshida4(state, system, dt, saved=None):
    """Yoshida's 4th-order symplectic composition of three leapfrog steps
    (w1, w0, w1) dt with w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1; three force passes a step.

    The middle step runs backwards in time (w0 < 0), where a drag would amplify
    (exp(+nu |w0| dt)) and blow up for a stiff drag; so the drag acts as the exact
    factor exp(-nu dt/2) before and after the composition: 4th order in the forces,
    2nd order in the drag, stable for any nu dt."""
    damp = exp(-0.5 * system.drag_rate * dt)
    kick_drift(state, 0.0, damp, 0.0, 0.0, saved)
    bad = -1
    for w in (_W1, _W0, _W1):
        found = _kdk(state, system, w * dt, (1.0, 0.5 * (w * dt)))
        bad = found if bad < 0 else bad
    kick_drift(state, 0.0, damp, 0.0, 0.0)
    return bad
