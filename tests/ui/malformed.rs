frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * * |d(r, 0)|;
}

fn main() {}
