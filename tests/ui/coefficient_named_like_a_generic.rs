// The generated code's generic parameters are `T`, `M` and `N`.
frechet::potential! {
    pub struct Bad {
        M: scalar,
    }
    density = M * |d(r, 0)|^2;
}

fn main() {}
