//! `y = x W + b` on host buffers for the inference kernels (the linear layers of every MLP of Section IV).
//! Weights are copied from burn's `Linear` (row-major `[d_in, d_out]`); products go through one `gemm` wrapper, which the fused training ops share.

use std::mem::MaybeUninit;

use burn::nn::Linear;
use burn::tensor::Tensor;

use super::NotF32;

/// `y = x W + b` with `W` `[d_in, d_out]` row-major, as burn's `Linear` stores it.
#[derive(Debug, Clone)]
pub struct Dense {
    /// Input features.
    pub d_in: usize,
    /// Output features.
    pub d_out: usize,
    /// `[d_in, d_out]` row-major.
    pub weight: Vec<f32>,
    /// `[d_out]`.
    pub bias: Vec<f32>,
}

impl Dense {
    /// The `Linear`s' weights side by side (columns of the first, then the second, ...);
    /// a missing bias is zeros.
    pub fn side_by_side(linears: &[&Linear]) -> Result<Self, NotF32> {
        let host = |tensor: Tensor<2>| tensor.into_data().try_to_vec::<f32>().map_err(|e| NotF32(format!("{e:?}")));
        let [d_in, _] = linears[0].weight.dims();
        let widths: Vec<usize> = linears.iter().map(|linear| linear.weight.dims()[1]).collect();
        let d_out = widths.iter().sum();
        let mut weight = vec![0.0f32; d_in * d_out];
        let mut bias = vec![0.0f32; d_out];
        let mut column = 0;
        for (linear, &width) in linears.iter().zip(&widths) {
            assert_eq!(linear.weight.dims()[0], d_in, "side-by-side layers read the same input");
            let values = host(linear.weight.val())?;
            for row in 0..d_in {
                weight[row * d_out + column..row * d_out + column + width]
                    .copy_from_slice(&values[row * width..(row + 1) * width]);
            }
            if let Some(b) = &linear.bias {
                let values = host(b.val().unsqueeze::<2>())?;
                bias[column..column + width].copy_from_slice(&values);
            }
            column += width;
        }
        Ok(Self { d_in, d_out, weight, bias })
    }

    /// `out = x W + b` for `rows` rows of `x` (`out` is resized).
    pub fn apply(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        self.product(x, rows, out);
        add_bias(out, &self.bias, false);
    }

    /// `out = x W` without the bias, for kernels that add it in a later pass over the
    /// same values (`out` is resized).
    pub fn product(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        assert_eq!(x.len(), rows * self.d_in, "input of {} values for [{rows}, {}]", x.len(), self.d_in);
        let len = rows * self.d_out;
        out.clear();
        out.reserve(len);
        matmul_into(x, &self.weight, &mut out.spare_capacity_mut()[..len], rows, self.d_in, self.d_out);
        // SAFETY: `matmul_into` wrote all `len` elements of the spare capacity.
        unsafe { out.set_len(len) };
    }
}

/// `out += a b` (`accumulate`) or `out = a b` for row-major `a` `[m, k]`, `b` `[k, n]`,
/// `out` `[m, n]`, on this thread.
///
/// # Panics
/// If a slice's length does not match its shape.
pub fn matmul(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, accumulate: bool) {
    assert_eq!(out.len(), m * n, "output of {} values for [{m}, {n}]", out.len());
    if k == 0 && !accumulate {
        out.fill(0.0);
    }
    // SAFETY: `out` holds m n initialised elements (checked above) and is borrowed
    // mutably, so it aliases neither input.
    unsafe { gemm_into(out.as_mut_ptr(), accumulate, Operand::rows(a, k), Operand::rows(b, n), m, k, n, Threads::One) };
}

/// `out = a b` into uninitialised memory (no zero-fill first) for row-major `a`
/// `[m, k]`, `b` `[k, n]`, `out` `[m, n]`, on this thread; every element is written.
///
/// # Panics
/// If a slice's length does not match its shape.
pub fn matmul_into(a: &[f32], b: &[f32], out: &mut [MaybeUninit<f32>], m: usize, k: usize, n: usize) {
    assert_eq!(out.len(), m * n, "output of {} values for [{m}, {n}]", out.len());
    if k == 0 {
        out.fill(MaybeUninit::new(0.0));
        return;
    }
    // SAFETY: `out` holds m n elements, borrowed mutably; with read_dst = false gemm only
    // writes them, and `MaybeUninit<f32>` has the layout of `f32`.
    unsafe {
        gemm_into(
            out.as_mut_ptr().cast::<f32>(),
            false,
            Operand::rows(a, k),
            Operand::rows(b, n),
            m,
            k,
            n,
            Threads::One,
        )
    };
}

/// A row-major matrix as a product reads it: directly, or transposed by its strides
/// (no copy).
#[derive(Debug, Clone, Copy)]
pub struct Operand<'a> {
    values: &'a [f32],
    /// (column stride, row stride) of the matrix as the product reads it.
    strides: (isize, isize),
}

impl<'a> Operand<'a> {
    /// The row-major matrix with `columns` columns.
    pub fn rows(values: &'a [f32], columns: usize) -> Self {
        Self { values, strides: (1, columns as isize) }
    }

    /// The transpose of the row-major matrix with `columns` columns.
    pub fn transposed(values: &'a [f32], columns: usize) -> Self {
        Self { values, strides: (columns as isize, 1) }
    }
}

/// Where a product runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Threads {
    /// On the calling thread.
    One,
    /// Split over the rayon pool when it has at least 192^3 multiply-adds (burn-flex's
    /// threshold for its matmul), on the calling thread otherwise.
    PoolWhenLarge,
}

/// dst := a b, or dst += a b when `read_dst`, for `a` `[m, k]`, `b` `[k, n]` and a
/// row-major `[m, n]` dst; nothing to do when a dimension is 0.
///
/// # Safety
/// `dst` must be valid for m n writes, alias neither operand, and be initialised when
/// `read_dst`.
///
/// # Panics
/// If an operand's length does not match its shape.
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm_into(
    dst: *mut f32,
    read_dst: bool,
    a: Operand<'_>,
    b: Operand<'_>,
    m: usize,
    k: usize,
    n: usize,
    threads: Threads,
) {
    assert_eq!(a.values.len(), m * k, "lhs of {} values for [{m}, {k}]", a.values.len());
    assert_eq!(b.values.len(), k * n, "rhs of {} values for [{k}, {n}]", b.values.len());
    if m == 0 || n == 0 || k == 0 {
        return;
    }
    const PARALLEL_THRESHOLD: usize = 192 * 192 * 192;
    let parallelism =
        match threads == Threads::PoolWhenLarge && PARALLEL_THRESHOLD <= m.saturating_mul(n).saturating_mul(k) {
            true => gemm::Parallelism::Rayon(0),
            false => gemm::Parallelism::None,
        };
    // SAFETY: the operands hold exactly their [rows, columns] elements (checked above)
    // and their strides index a row-major matrix or its transpose inside them; dst is
    // the caller's (this function's contract).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            read_dst,
            a.values.as_ptr(),
            a.strides.0,
            a.strides.1,
            b.values.as_ptr(),
            b.strides.0,
            b.strides.1,
            if read_dst { 1.0f32 } else { 0.0f32 },
            1.0f32,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// Adds `bias` to every row of `x` (`[rows, bias.len()]`), then applies a ReLU when `relu`.
pub fn add_bias(x: &mut [f32], bias: &[f32], relu: bool) {
    for row in x.chunks_exact_mut(bias.len()) {
        match relu {
            true => row.iter_mut().zip(bias).for_each(|(v, b)| *v = (*v + b).max(0.0)),
            false => row.iter_mut().zip(bias).for_each(|(v, b)| *v += b),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matmul_adds_or_writes_the_product() {
        let a = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]; // [2, 3]
        let b = [1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0]; // [3, 2]
        let mut out = vec![10.0f32, 20.0, 30.0, 40.0];
        matmul(&a, &b, &mut out, 2, 3, 2, true);
        assert_eq!(out, [14.0, 25.0, 40.0, 51.0]);
        matmul(&a, &b, &mut out, 2, 3, 2, false);
        assert_eq!(out, [4.0, 5.0, 10.0, 11.0]);
        let dense = Dense { d_in: 3, d_out: 2, weight: b.to_vec(), bias: vec![0.5, -0.5] };
        let mut written = vec![7.0f32; 1]; // reused scratch of another size
        dense.product(&a, 2, &mut written);
        assert_eq!(written, [4.0, 5.0, 10.0, 11.0]);
        dense.apply(&a, 2, &mut written);
        assert_eq!(written, [4.5, 4.5, 10.5, 10.5]);
    }
}
