fn main() {
    println!("tgxc");
}
