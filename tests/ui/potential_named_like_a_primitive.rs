// A struct named like a primitive type would shadow it in the generated code.
frechet::potential! {
    pub struct usize {
        c: scalar,
    }
    density = c * |d(r, 0)|^2;
}

fn main() {}
