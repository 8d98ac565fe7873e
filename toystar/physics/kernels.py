"""The smoothing kernels compiled: W(r, h), dW/dr and their branch-free forms, of any
kernel in the registry (toystar/physics/smoothing_kernels), chosen by its id.

A kernel is one object in a file of its own (``smoothing_kernels/kernel.py`` says what
it gives); nothing here names one. Each function below takes the kernel's id and
selects that kernel's form: a chain of compiled ``if kernel == id`` links (made from
the registry with ``id_chain``, toystar/compile/specialise.py), which numba inlines. In the pair loops the id is a
compile-time constant (compile/pair_passes.py), so the chain folds to the one kernel's
arithmetic: the same machine code a hand-written branch gives.

The pair terms call kernel_value and kernel_gradient, which take 1/h (a multiplication
per pair instead of a division), and read the branch-free shapes: W(r, h) =
KERNEL_NORM[kernel] / h^3 * kernel_shape(q) and dW/dr = KERNEL_NORM[kernel] / h^4 *
kernel_shape_dq(q), q = r/h. tests/test_kernels.py checks them against the textbook
kernel_w / kernel_dwdr for every kernel in the registry.
"""

from numba import njit

from toystar.compile.specialise import id_chain
from toystar.physics import CUBIC_SPLINE, KERNEL_HELP, KERNELS  # noqa: F401
from toystar.physics.smoothing_kernels import REGISTRY

KERNEL_NORM = tuple(kernel.norm for kernel in REGISTRY)


# -- the chain's links: ID, FORM and OTHERWISE are bound per kernel --------------------

def _select_q(q, kernel):
    if kernel == ID:  # noqa: F821
        return FORM(q)  # noqa: F821
    return OTHERWISE(q, kernel)  # noqa: F821


def _last_q(q, kernel):
    return FORM(q)  # noqa: F821


def _select_rh(r, h, kernel):
    if kernel == ID:  # noqa: F821
        return FORM(r, h)  # noqa: F821
    return OTHERWISE(r, h, kernel)  # noqa: F821


def _last_rh(r, h, kernel):
    return FORM(r, h)  # noqa: F821


def _by_kernel(form, select, last):
    """form(kernel) of every kernel in the registry, behind one function of the id (the
    last kernel's form where no id matched: ids outside the registry are never made)."""
    forms = [njit(cache=True, inline="always")(getattr(kernel, form)) for kernel in REGISTRY]
    return id_chain(select, last, forms, f"{form}_k", inline="always")


_W = _by_kernel("w", _select_rh, _last_rh)
_DW_DR = _by_kernel("dw_dr", _select_rh, _last_rh)
kernel_shape = _by_kernel("shape", _select_q, _last_q)
kernel_shape.__doc__ = "kernel_shape(q, kernel): W h^3 / norm as a function of q = r/h, branch-free."
kernel_shape_dq = _by_kernel("shape_dq", _select_q, _last_q)
kernel_shape_dq.__doc__ = "kernel_shape_dq(q, kernel): d kernel_shape / dq, branch-free."


@njit(cache=True)
def kernel_w(r, h, kernel):
    """W(r, h), the textbook form (the O(N^2) references use it)."""
    return _W(r, h, kernel)


@njit(cache=True)
def kernel_dwdr(r, h, kernel):
    """dW/dr (r, h), the textbook form; the gradient is grad_i W_ij = dW/dr (x_i - x_j) / r."""
    return _DW_DR(r, h, kernel)


@njit(cache=True, inline="always")
def kernel_value(r, inv_h, kernel):
    """W(r, h), branch-free, from 1/h."""
    return KERNEL_NORM[kernel] * inv_h * inv_h * inv_h * kernel_shape(r * inv_h, kernel)


@njit(cache=True, inline="always")
def kernel_gradient(r, inv_h, kernel):
    """dW/dr (r, h), branch-free, from 1/h; grad_i W_ij = dW/dr (x_i - x_j)/r."""
    inv_h2 = inv_h * inv_h
    return KERNEL_NORM[kernel] * inv_h2 * inv_h2 * kernel_shape_dq(r * inv_h, kernel)
