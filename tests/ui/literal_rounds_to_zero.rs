// A nonzero literal below the smallest float, which would silently drop its term.
frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * |r|^2 + 1e-400 * |d(r, 0)|^2;
}

fn main() {}
