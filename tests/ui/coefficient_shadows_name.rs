frechet::potential! {
    pub struct Bad {
        r: scalar,
    }
    density = r * |d(r, 0)|^2;
}

fn main() {}
