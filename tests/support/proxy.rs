//! A userspace delay proxy (this kernel has no netem): TCP from a local port to an upstream
//! address, every chunk held for a fixed delay in each direction, order kept.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The proxy's listening port; it runs until the test process ends.
pub struct DelayProxy {
    pub port: u16,
}

impl DelayProxy {
    /// Forwards connections to `127.0.0.1:port` on to `upstream`, each direction `delay` late.
    pub fn start(upstream: SocketAddr, delay: Duration) -> DelayProxy {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        std::thread::spawn(move || {
            for down in listener.incoming().map_while(Result::ok) {
                let Ok(up) = TcpStream::connect(upstream) else { continue };
                for s in [&down, &up] {
                    let _ = s.set_nodelay(true);
                }
                pump(down.try_clone().unwrap(), up.try_clone().unwrap(), delay);
                pump(up, down, delay);
            }
        });
        DelayProxy { port }
    }
}

/// Copies `from` to `to`, each chunk `delay` after it was read.
fn pump(mut from: TcpStream, mut to: TcpStream, delay: Duration) {
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        for (t, chunk) in rx {
            if let Some(wait) = (t + delay).checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
            if to.write_all(&chunk).is_err() {
                break;
            }
        }
        let _ = to.shutdown(Shutdown::Write);
    });
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n) = from.read(&mut buf) {
            if n == 0 || tx.send((Instant::now(), buf[..n].to_vec())).is_err() {
                break;
            }
        }
    });
}
