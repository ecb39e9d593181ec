fn main() {
    println!("palmflow: under construction");
}
