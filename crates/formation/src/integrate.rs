//! Fixed-step classical Runge–Kutta (RK4). The model returns derivatives; stepping
//! lives here so the model can be checked on its own.

use crate::model::State;

/// One RK4 step of ẋ = f(x) over `h`, with inputs held constant (zero-order hold).
pub fn rk4_step(f: impl Fn(&State) -> State, x: &State, h: f64) -> State {
    let add = |a: &State, b: &State, s: f64| State { eta: a.eta + b.eta * s, nu: a.nu + b.nu * s };
    let k1 = f(x);
    let k2 = f(&add(x, &k1, h / 2.0));
    let k3 = f(&add(x, &k2, h / 2.0));
    let k4 = f(&add(x, &k3, h));
    State {
        eta: x.eta + (k1.eta + (k2.eta + k3.eta) * 2.0 + k4.eta) * (h / 6.0),
        nu: x.nu + (k1.nu + (k2.nu + k3.nu) * 2.0 + k4.nu) * (h / 6.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector5;

    #[test]
    fn rk4_is_fourth_order_on_a_harmonic_oscillator() {
        // ẍ = −x with x(0) = 1: x(t) = cos t. Error must fall ~16× when h halves.
        let f = |s: &State| State { eta: s.nu, nu: -s.eta };
        let err = |h: f64| {
            let mut s = State { eta: Vector5::repeat(1.0), nu: Vector5::zeros() };
            let n = (2.0 / h).round() as usize;
            for _ in 0..n {
                s = rk4_step(f, &s, h);
            }
            (s.eta[0] - 2f64.cos()).abs()
        };
        let ratio = err(0.1) / err(0.05);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
