//! The infrastructure check: a `CanFdSocket` on vcan0 exchanges frames with another socket.

use socketcan::{
    CanAnyFrame, CanFdFrame, CanFdSocket, EmbeddedFrame, Frame as _, Socket, StandardId,
};
use std::time::Duration;

#[test]
fn canfd_socket_exchanges_a_frame_on_vcan0() {
    let tx = CanFdSocket::open("vcan0").expect("open vcan0 (tx)");
    let rx = CanFdSocket::open("vcan0").expect("open vcan0 (rx)");
    let data: Vec<u8> = (0u8..32).collect();
    let id = StandardId::new(0x2A5).expect("id");
    let frame = CanFdFrame::new(id, &data).expect("fd frame");
    tx.write_frame(&frame).expect("write");
    let got = rx
        .read_frame_timeout(Duration::from_secs(2))
        .expect("read within 2 s");
    match got {
        CanAnyFrame::Fd(f) => {
            assert_eq!(f.data(), &data[..]);
            assert_eq!(f.raw_id(), 0x2A5);
        }
        other => panic!("expected an FD frame, got {other:?}"),
    }
}
