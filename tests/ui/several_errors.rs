frechet::potential! {
    pub struct Bad {
        c: per_axis,
    }
    density = sum(j) c[j] * |r[0]| + cosh(r[1]) + <q, r> + stiffness;
}

frechet::potential! {
    pub struct AlsoBad {
        c: scalar,
    }
    density = c * |d(r, 0, 0, 0)|^2 + c[0] * |d(r, k)|;
}

fn main() {}
