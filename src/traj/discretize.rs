//! Exact discretisation of the linearised, time-dilated dynamics with a
//! first-order-hold control (thesis eqs. 4.40–4.45).
//!
//! Each segment k is mapped to normalised time τ ∈ [0, Δτ], Δτ = 1/(N − 1),
//! with its own dilation s_k (physical time t = s_k τ, so the segment lasts
//! s_k Δτ seconds and the final time is Σ s_k Δτ). With
//! u(τ) = λ⁻(τ) u_k + λ⁺(τ) u_{k+1}, λ⁻ = 1 − τ/Δτ, λ⁺ = τ/Δτ, the dynamics are
//! x' = s f(x, u). Linearised about the reference (x̄, ū, s̄):
//!
//! ```text
//! x_{k+1} ≈ A_k x_k + B⁻_k u_k + B⁺_k u_{k+1} + S_k s_k + z_k          (4.40)
//! ```
//!
//! where A_k = Φ(Δτ), the state-transition matrix of Φ' = s̄ A(τ) Φ, Φ(0) = I
//! (4.41), and B⁻, B⁺, S are the forward sensitivities of x(Δτ) to u_k, u_{k+1},
//! s_k, integrated alongside the reference trajectory (4.42–4.44):
//!
//! ```text
//! B⁻' = s̄ A B⁻ + s̄ B λ⁻,   B⁺' = s̄ A B⁺ + s̄ B λ⁺,   S' = s̄ A S + f(x̄, ū)
//! ```
//!
//! (identical to the thesis' Φ(Δτ) ∫ Φ⁻¹(τ) … dτ forms, without the inverse),
//! and z_k = x̂_{k+1} − A_k x̄_k − B⁻ ū_k − B⁺ ū_{k+1} − S_k s̄_k (4.45) with
//! x̂_{k+1} the nonlinear propagation from x̄_k. All of it by RK4 with
//! `substeps` steps per segment; the defect x̂_{k+1} − x̄_{k+1} is returned too.

use super::model::{Control, MatA, MatB, Model, State};

/// The discrete linear model of one segment.
#[derive(Debug, Clone)]
pub struct Segment {
    /// A_k = ∂x_{k+1}/∂x_k.
    pub a: MatA,
    /// B⁻_k = ∂x_{k+1}/∂u_k.
    pub bm: MatB,
    /// B⁺_k = ∂x_{k+1}/∂u_{k+1}.
    pub bp: MatB,
    /// S_k = ∂x_{k+1}/∂s_k.
    pub s: State,
    /// Affine residual z_k.
    pub z: State,
    /// Nonlinear propagation of x̄_k to the end of the segment.
    pub x_end: State,
}

#[derive(Clone)]
struct Aug {
    x: State,
    phi: MatA,
    bm: MatB,
    bp: MatB,
    s: State,
}

impl Aug {
    fn axpy(&self, h: f64, d: &Aug) -> Aug {
        Aug {
            x: self.x + d.x * h,
            phi: self.phi + d.phi * h,
            bm: self.bm + d.bm * h,
            bp: self.bp + d.bp * h,
            s: self.s + d.s * h,
        }
    }
}

fn deriv(model: &Model, st: &Aug, tau_frac: f64, u0: &Control, u1: &Control, sd: f64) -> Aug {
    let lm = 1.0 - tau_frac;
    let lp = tau_frac;
    let u = u0 * lm + u1 * lp;
    let (f, a, b) = model.f_jac(&st.x, &u, true);
    let sa = a * sd;
    let sb = b * sd;
    Aug {
        x: f * sd,
        phi: sa * st.phi,
        bm: sa * st.bm + sb * lm,
        bp: sa * st.bp + sb * lp,
        s: sa * st.s + f,
    }
}

/// Discretises one segment of normalised length `dtau` about x̄_k, ū_k, ū_{k+1}, s̄_k.
pub fn segment(
    model: &Model,
    x0: &State,
    u0: &Control,
    u1: &Control,
    sd: f64,
    dtau: f64,
    substeps: usize,
) -> Segment {
    let mut st = Aug {
        x: *x0,
        phi: MatA::identity(),
        bm: MatB::zeros(),
        bp: MatB::zeros(),
        s: State::zeros(),
    };
    let n = substeps.max(1);
    let h = dtau / n as f64;
    for i in 0..n {
        let f0 = i as f64 / n as f64;
        let fh = (i as f64 + 0.5) / n as f64;
        let f1 = (i as f64 + 1.0) / n as f64;
        let k1 = deriv(model, &st, f0, u0, u1, sd);
        let k2 = deriv(model, &st.axpy(h / 2.0, &k1), fh, u0, u1, sd);
        let k3 = deriv(model, &st.axpy(h / 2.0, &k2), fh, u0, u1, sd);
        let k4 = deriv(model, &st.axpy(h, &k3), f1, u0, u1, sd);
        st = Aug {
            x: st.x + (k1.x + k2.x * 2.0 + k3.x * 2.0 + k4.x) * (h / 6.0),
            phi: st.phi + (k1.phi + k2.phi * 2.0 + k3.phi * 2.0 + k4.phi) * (h / 6.0),
            bm: st.bm + (k1.bm + k2.bm * 2.0 + k3.bm * 2.0 + k4.bm) * (h / 6.0),
            bp: st.bp + (k1.bp + k2.bp * 2.0 + k3.bp * 2.0 + k4.bp) * (h / 6.0),
            s: st.s + (k1.s + k2.s * 2.0 + k3.s * 2.0 + k4.s) * (h / 6.0),
        };
    }
    let z = st.x - st.phi * x0 - st.bm * u0 - st.bp * u1 - st.s * sd;
    Segment {
        a: st.phi,
        bm: st.bm,
        bp: st.bp,
        s: st.s,
        z,
        x_end: st.x,
    }
}

/// Nonlinear propagation only (no sensitivities) from `x0` over physical time
/// `dt_s` with the FOH control between `u0` and `u1`, RK4 with `steps` steps;
/// calls `visit(t_s, x, u)` at the start and after every step.
pub fn propagate(
    model: &Model,
    x0: &State,
    u0: &Control,
    u1: &Control,
    dt_s: f64,
    steps: usize,
    mut visit: impl FnMut(f64, &State, &Control),
) -> State {
    let n = steps.max(1);
    let h = dt_s / n as f64;
    let uat = |frac: f64| u0 * (1.0 - frac) + u1 * frac;
    let mut x = *x0;
    visit(0.0, &x, u0);
    for i in 0..n {
        let f0 = i as f64 / n as f64;
        let fh = (i as f64 + 0.5) / n as f64;
        let f1 = (i as f64 + 1.0) / n as f64;
        let k1 = model.f(&x, &uat(f0));
        let k2 = model.f(&(x + k1 * (h / 2.0)), &uat(fh));
        let k3 = model.f(&(x + k2 * (h / 2.0)), &uat(fh));
        let k4 = model.f(&(x + k3 * h), &uat(f1));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        visit((i + 1) as f64 * h, &x, &uat(f1));
    }
    x
}
