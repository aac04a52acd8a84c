frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * cosh(r[0]);
}

fn main() {}
