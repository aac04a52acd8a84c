// Rust's and Python's `**` for a power.
frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * (|d(r, 0)| - 1)**2;
}

fn main() {}
