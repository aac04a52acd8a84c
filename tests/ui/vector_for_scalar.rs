frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * exp(d(r, 0));
}

fn main() {}
