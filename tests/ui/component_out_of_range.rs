// A component past any dimension (and past u64).
frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * r[18446744073709551616];
}

fn main() {}
