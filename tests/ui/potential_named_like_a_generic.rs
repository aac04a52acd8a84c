// The generated code's generic parameters are `T`, `M` and `N`.
frechet::potential! {
    pub struct T {
        c: scalar,
    }
    density = c * |d(r, 0)|^2;
}

fn main() {}
