frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * atan2(r[0]);
}

fn main() {}
