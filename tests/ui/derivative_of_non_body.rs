frechet::potential! {
    pub struct Bad {
        c: scalar,
    }
    density = c * |d(q, 0)|^2;
}

fn main() {}
