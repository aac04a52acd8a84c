// An integer literal that floating point cannot hold exactly (it would be 1e20).
frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * r[0]^99999999999999999999;
}

fn main() {}
