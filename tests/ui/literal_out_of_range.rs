// A literal beyond the largest finite float.
frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * |r|^2 * 1e400;
}

fn main() {}
