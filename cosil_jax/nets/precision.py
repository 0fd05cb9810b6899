"""Matrix products with a chosen input precision and float32 accumulation.

`network.matmul_dtype: bfloat16` rounds both operands of every network matmul to
bfloat16 and accumulates in float32; parameters, optimiser state, activations and the
recurrent state stay float32. On CPUs with AMX or AVX512-BF16 units XLA runs such
products 2.5-4.5x faster than float32 ones (benchmarks/throughput.py). Autodiff of a
cast-then-dot would run the backward products in float32, so the backward pass here is
written out: both gradient products take bfloat16 operands too.
"""
import functools

import jax
import jax.numpy as jnp

MATMUL_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}


def _product(x, w, dtype):
    return jnp.matmul(x.astype(dtype), w.astype(dtype), preferred_element_type=jnp.float32)


@functools.partial(jax.custom_vjp, nondiff_argnums=(2,))
def _low_precision_matmul(x, w, dtype):
    return _product(x, w, dtype)


def _forward(x, w, dtype):
    # The residuals are kept in the low precision: the backward only uses them rounded.
    return _product(x, w, dtype), (x.astype(dtype), w.astype(dtype))


def _backward(dtype, residuals, g):
    x, w = residuals
    return _product(g, w.T, dtype), _product(x.T, g, dtype)


_low_precision_matmul.defvjp(_forward, _backward)


def matmul(x: jax.Array, w: jax.Array, dtype=jnp.float32) -> jax.Array:
    """x [N, K] @ w [K, M] in float32, or with `dtype` operands and a float32 result."""
    if dtype == jnp.float32:
        return x @ w
    return _low_precision_matmul(x, w, dtype)


def dot_general_for(dtype):
    """A `dot_general` for flax's nn.Dense that multiplies through `matmul`."""
    if dtype == jnp.float32:
        return None  # flax's default: lax.dot_general in float32

    def dot_general(lhs, rhs, dimension_numbers, precision=None, preferred_element_type=None):
        (contract_lhs, contract_rhs), batch = dimension_numbers
        if tuple(contract_lhs) != (lhs.ndim - 1,) or tuple(contract_rhs) != (0,) or batch != ((), ()):
            raise ValueError(f"dot_general_for supports dense layers only, got {dimension_numbers}")
        lead = lhs.shape[:-1]
        out = matmul(lhs.reshape(-1, lhs.shape[-1]), rhs, dtype)
        return out.reshape(lead + out.shape[-1:])

    return dot_general
