//! The paper's three internal potentials, declared with [`crate::potential!`].
//!
//! Equation numbers refer to Hattori & Asakura, "Mathematically Rigorous Formulation of Cloth
//! Simulation Algorithm in 3DCG Animation". The rest shape `s` is arbitrary: nothing here
//! assumes it is arc-length parametrised.

crate::potential! {
    /// Bending (eq. 12): `Σ_j c_j (|∂²_j r| − |∂²_j s|)²`. Its Euler–Lagrange operator is
    /// eq. (16), `2 Σ_j ∂²_j { c_j (1 − |∂²_j s| / |∂²_j r|) ∂²_j r }`.
    pub struct Bending {
        /// Bending stiffness along each axis, `c_bend^j`.
        c: per_axis,
    }
    density = sum(j) c[j] * (|d(r, j, j)| - |d(s, j, j)|)^2;

    /// Stretch (eq. 19): `Σ_j c_j (|∂_j r| − |∂_j s|)²`. Its Euler–Lagrange operator is
    /// eq. (21), `−2 Σ_j ∂_j { c_j (1 − |∂_j s| / |∂_j r|) ∂_j r }`.
    pub struct Stretch {
        /// Stretch stiffness along each axis, `c_stretch^j`.
        c: per_axis,
    }
    density = sum(j) c[j] * (|d(r, j)| - |d(s, j)|)^2;

    /// Shear (eq. 24): `Σ_j Σ_{k≠j} c_jk (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>)²` over ordered
    /// pairs. With `c_jk = c_kj` (eq. 25) its Euler–Lagrange operator is eq. (26),
    /// `−4 Σ_j Σ_{k≠j} ∂_k { c_jk (<∂_j r, ∂_k r> − <∂_j s, ∂_k s>) ∂_j r }`.
    pub struct Shear {
        /// Shear stiffness of each ordered pair of axes, `c_shear^{jk}`.
        c: per_pair,
    }
    density = sum(j, k != j) c[j][k] * (<d(r, j), d(r, k)> - <d(s, j), d(s, k)>)^2;
}
