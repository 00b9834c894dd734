use ros2_client::dds::rustdds::serialization::{
    deserialize_from_cdr_with_rep_id, to_writer_with_rep_id,
};
use ros2_client::dds::rustdds::{RepresentationIdentifier, GUID};
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, ListParametersRequest,
};
use ros2_client::{Gid, RmwRequestId};
use serde::{Deserialize, Serialize};

use super::*;

const LE: RepresentationIdentifier = RepresentationIdentifier::CDR_LE;

fn cdr<T: Serialize>(value: &T) -> Vec<u8> {
    let mut out = Vec::new();
    to_writer_with_rep_id(&mut out, value, LE).unwrap();
    out
}

fn get_request(names: &[&str]) -> GetParametersRequest {
    GetParametersRequest {
        names: names.iter().map(|n| n.to_string()).collect(),
    }
}

/// A header as rmw_cyclonedds_cpp writes it on a little-endian host: the client's 64-bit
/// request-writer handle, then the request's sequence number.
fn cyclone_header(guid: u64, seq: i64) -> [u8; CYCLONE_HEADER_LEN] {
    let mut h = [0; CYCLONE_HEADER_LEN];
    h[..8].copy_from_slice(&guid.to_le_bytes());
    h[8..].copy_from_slice(&seq.to_le_bytes());
    h
}

fn with_header(header: [u8; CYCLONE_HEADER_LEN], body: &[u8]) -> Vec<u8> {
    let mut v = header.to_vec();
    v.extend_from_slice(body);
    v
}

fn gid(last: u8) -> Gid {
    let mut b = [0x01u8; 16];
    b[15] = last;
    Gid::from(GUID::from_bytes(b))
}

fn id(client: Gid) -> RmwRequestId {
    RmwRequestId {
        writer_gid: client,
        sequence_number: 1,
    }
}

#[test]
fn incoming_keeps_every_byte_of_the_payload() {
    let payload = with_header(cyclone_header(7, 1), &cdr(&get_request(&["method"])));
    let (incoming, used) =
        deserialize_from_cdr_with_rep_id::<Incoming<GetParametersRequest>>(&payload, LE).unwrap();
    assert_eq!(incoming.bytes, payload);
    assert_eq!(used, payload.len());
    // and back, byte for byte
    assert_eq!(cdr(&incoming), payload);
}

#[test]
fn an_enhanced_request_decodes_without_a_header() {
    let bytes = cdr(&get_request(&["method", "body_frame"]));
    let (form, req) = decode::<GetParametersRequest>(&bytes, false).unwrap();
    assert_eq!(form, Form::Enhanced);
    assert_eq!(req.names, ["method", "body_frame"]);
}

#[test]
fn a_cyclone_request_decodes_after_its_header_and_keeps_it() {
    let header = cyclone_header(0x1234_5678_9abc_def0, 42);
    let bytes = with_header(header, &cdr(&get_request(&["method"])));
    let (form, req) = decode::<GetParametersRequest>(&bytes, true).unwrap();
    assert_eq!(form, Form::Cyclone(header));
    assert_eq!(req.names, ["method"]);
}

#[test]
fn a_request_shorter_than_the_header_is_refused_with_its_size() {
    let err = decode::<ListParametersRequest>(&[0; 12], true)
        .err()
        .unwrap();
    assert!(err.contains("12 bytes"), "{err}");
}

#[test]
fn a_cyclone_request_read_without_its_header_does_not_decode() {
    // The first u32 would be the names' count: here the low half of the client's handle.
    let bytes = with_header(
        cyclone_header(0x0000_0001_0000_ff00, 3),
        &cdr(&get_request(&["method"])),
    );
    let err = decode::<GetParametersRequest>(&bytes, false).err().unwrap();
    assert!(err.contains("Enhanced"), "{err}");
}

/// A body with CDR padding: u8 at 0, 7 bytes of padding, f64 at 8.
#[derive(Serialize, Deserialize, Debug, PartialEq)]
struct Padded {
    a: u8,
    b: f64,
}

#[test]
fn a_cyclone_reply_is_the_header_then_the_body_laid_out_as_alone() {
    let body = Padded { a: 1, b: 2.5 };
    let header = cyclone_header(9, 5);
    let bytes = cdr(&Reply::new(Form::Cyclone(header), body));
    let alone = cdr(&Padded { a: 1, b: 2.5 });
    assert_eq!(alone.len(), 16, "u8, 7 bytes of padding, f64");
    assert_eq!(bytes, with_header(header, &alone));
}

#[test]
fn an_enhanced_reply_is_the_body_alone() {
    let reply = GetParametersResponse { values: vec![] };
    let bytes = cdr(&Reply::new(Form::Enhanced, reply));
    assert_eq!(bytes, cdr(&GetParametersResponse { values: vec![] }));
}

/// A `PID_USER_DATA` value as RustDDS keeps it: a CDR octet sequence, length first.
fn pid_user_data(text: &[u8]) -> Vec<u8> {
    let mut v = (text.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(text);
    v.resize(v.len().div_ceil(4) * 4, 0);
    v
}

#[test]
fn only_a_clientid_key_marks_a_cyclone_client() {
    let yes: [&[u8]; 2] = [
        b"clientid=1.10.2a.8f.5c.3d.0.0.0.0.0.0.0.0.0.1;",
        b"typehash=RIHS01_abc;clientid=1.10;",
    ];
    let no: [&[u8]; 3] = [b"serviceid=1.10.2a;", b"typehash=RIHS01_ab12;", b""];
    for text in yes {
        assert!(is_cyclone_client(&pid_user_data(text)), "{text:?}");
        assert!(is_cyclone_client(text), "without its length: {text:?}");
    }
    for text in no {
        assert!(!is_cyclone_client(&pid_user_data(text)), "{text:?}");
        assert!(!is_cyclone_client(text), "without its length: {text:?}");
    }
}

#[test]
fn a_user_data_length_in_big_endian_is_understood_too() {
    let text = b"clientid=1.10;";
    let mut v = (text.len() as u32).to_be_bytes().to_vec();
    v.extend_from_slice(text);
    v.extend_from_slice(&[0, 0]);
    assert!(is_cyclone_client(&v));
}

fn taken(
    client: Gid,
    bytes: Vec<u8>,
) -> Result<(RmwRequestId, Incoming<GetParametersRequest>), String> {
    Ok((id(client), Incoming::from_bytes(bytes)))
}

#[test]
fn a_writer_that_announced_a_clientid_is_answered_in_the_cyclone_form() {
    let mut forms = ClientForms::default();
    let header = cyclone_header(77, 1);
    let bytes = with_header(header, &cdr(&get_request(&["method"])));
    let req = forms
        .accept_with("get_parameters", taken(gid(3), bytes.clone()), |_| {
            Some(pid_user_data(b"clientid=1.10.aa;"))
        })
        .unwrap()
        .unwrap();
    assert_eq!(req.form, Form::Cyclone(header));
    assert_eq!(req.body.names, ["method"]);
    // The verdict is kept: no second look-up for that client.
    let again = forms
        .accept_with(
            "get_parameters",
            taken(gid(3), bytes),
            |_| -> Option<Vec<u8>> { panic!("looked up again") },
        )
        .unwrap()
        .unwrap();
    assert_eq!(again.form, Form::Cyclone(header));
}

#[test]
fn an_identity_discovery_does_not_know_as_a_writer_is_answered_in_the_enhanced_form() {
    // rmw_fastrtps's identity is its reply reader's GUID: no writer of that GUID exists.
    let mut forms = ClientForms::default();
    let req = forms
        .accept_with(
            "get_parameters",
            taken(gid(4), cdr(&get_request(&["x"]))),
            |_| None,
        )
        .unwrap()
        .unwrap();
    assert_eq!(req.form, Form::Enhanced);
    // A writer without `clientid=` (rmw_fastrtps announces `typehash=`) is Enhanced too.
    let req = forms
        .accept_with(
            "get_parameters",
            taken(gid(5), cdr(&get_request(&["y"]))),
            |_| Some(pid_user_data(b"typehash=RIHS01_00;")),
        )
        .unwrap()
        .unwrap();
    assert_eq!(req.form, Form::Enhanced);
    assert_eq!(req.body.names, ["y"]);
}

#[test]
fn an_undecodable_request_is_counted_every_time_and_logged_once_per_client() {
    let mut forms = ClientForms::default();
    let garbage = vec![0xff; 8];
    let first = forms.accept_with("get_parameters", taken(gid(6), garbage.clone()), |_| None);
    let warning = first.err().expect("the first is logged");
    assert!(
        warning.contains("get_parameters") && warning.contains("8 bytes"),
        "{warning}"
    );
    assert!(
        warning.contains("0101010101010101010101010101010"),
        "names the client: {warning}"
    );
    let second = forms.accept_with("get_parameters", taken(gid(6), garbage.clone()), |_| None);
    assert!(
        matches!(second, Ok(None)),
        "the second from that client is not logged"
    );
    let other = forms.accept_with("get_parameters", taken(gid(7), garbage), |_| None);
    assert!(other.is_err(), "another client's is logged");
    assert_eq!(forms.undecodable(), 3);
}

#[test]
fn a_request_the_server_could_not_read_is_counted_and_logged() {
    let mut forms = ClientForms::default();
    let failed: Result<(RmwRequestId, Incoming<GetParametersRequest>), String> =
        Err("unsupported encoding".into());
    let warning = forms
        .accept_with("list_parameters", failed, |_| None)
        .err()
        .unwrap();
    assert!(warning.contains("unsupported encoding"), "{warning}");
    assert_eq!(forms.undecodable(), 1);
}
