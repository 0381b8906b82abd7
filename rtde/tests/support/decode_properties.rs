//! The RTDE decoders' properties on one input, shared by the libFuzzer target
//! (`fuzz/fuzz_targets/decode.rs`, nightly) and the seeded mutation test on stable
//! (`rtde/tests/decode_fuzz.rs`, run in CI): framing (whole and split reads), every package type
//! in both directions, two fixed recipes, and encode/decode round trips.
//!
//! Input layout: byte 0 picks where the rest is split into two reads; bytes 1.. are the stream.

use std::sync::LazyLock;

use rtde::{ClientPackage, DecodeError, Framer, Recipe, ServerPackage};

/// ur_rtde's receive-interface recipe (a subset of what `RTDEReceiveInterface` asks for).
static OUTPUT_RECIPE: LazyLock<Recipe> = LazyLock::new(|| {
    recipe(
        1,
        &[
            "timestamp",
            "actual_q",
            "actual_TCP_force",
            "joint_mode",
            "robot_mode",
            "actual_digital_output_bits",
            "runtime_state",
        ],
    )
});

/// ur_rtde's control-interface input recipe (command registers plus digital outputs).
static INPUT_RECIPE: LazyLock<Recipe> = LazyLock::new(|| {
    recipe(
        2,
        &[
            "input_int_register_24",
            "input_double_register_24",
            "input_double_register_25",
            "input_double_register_26",
            "input_double_register_27",
            "input_double_register_28",
            "input_double_register_29",
            "standard_digital_output_mask",
            "standard_digital_output",
        ],
    )
});

fn recipe(id: u8, names: &[&str]) -> Recipe {
    let names: Vec<String> = names.iter().map(|&n| n.to_owned()).collect();
    Recipe::new(id, &names).expect("fixed recipe names are all known")
}

/// Every package the framer yields, and how the stream ended (`Err` = out of step).
type Framed = (Vec<(u8, Vec<u8>)>, Result<(), DecodeError>);

fn drain(framer: &mut Framer, out: &mut Vec<(u8, Vec<u8>)>) -> Result<(), DecodeError> {
    while let Some(package) = framer.next_package()? {
        out.push(package);
    }
    Ok(())
}

fn frame_whole(stream: &[u8]) -> Framed {
    let mut framer = Framer::new();
    let mut packages = Vec::new();
    framer.push(stream);
    let end = drain(&mut framer, &mut packages);
    (packages, end)
}

fn frame_split(first: &[u8], second: &[u8]) -> Framed {
    let mut framer = Framer::new();
    let mut packages = Vec::new();
    framer.push(first);
    let mut end = drain(&mut framer, &mut packages);
    if end.is_ok() {
        framer.push(second);
        end = drain(&mut framer, &mut packages);
    }
    (packages, end)
}

/// Frame `bytes` (one encoded package) and return its single (type, payload).
fn reframe(bytes: &[u8]) -> (u8, Vec<u8>) {
    let mut framer = Framer::new();
    framer.push(bytes);
    let package = framer
        .next_package()
        .expect("an encoded package frames")
        .expect("an encoded package is complete");
    assert_eq!(
        framer.pending(),
        0,
        "an encoded package is exactly one package"
    );
    package
}

/// Equality that treats two doubles as equal when their bits are (NaN included).
fn same_client(a: &ClientPackage, b: &ClientPackage) -> bool {
    match (a, b) {
        (
            ClientPackage::SetupOutputs {
                frequency: fa,
                names: na,
            },
            ClientPackage::SetupOutputs {
                frequency: fb,
                names: nb,
            },
        ) => fa.to_bits() == fb.to_bits() && na == nb,
        _ => a == b,
    }
}

fn client_round_trip(kind: u8, p: &ClientPackage) {
    let Ok(bytes) = p.encode() else { return };
    let (kind2, payload2) = reframe(&bytes);
    assert_eq!(kind2, kind, "client package type changed on re-encode");
    let q = ClientPackage::decode(kind2, &payload2).expect("a re-encoded client package decodes");
    assert!(
        same_client(p, &q),
        "client round trip differs:\n decoded  {p:?}\n re-coded {q:?}"
    );
}

fn server_round_trip(kind: u8, p: &ServerPackage) {
    let Ok(bytes) = p.encode() else { return };
    let (kind2, payload2) = reframe(&bytes);
    assert_eq!(kind2, kind, "server package type changed on re-encode");
    let q = ServerPackage::decode(kind2, &payload2).expect("a re-encoded server package decodes");
    assert_eq!(p, &q, "server round trip differs");
}

/// Decode `fields` with `recipe`; when that works, the values re-encode to the same bytes.
/// (Neither fixed recipe has a BOOL field, the one type whose decoding is not byte-exact.)
fn recipe_round_trip(recipe: &Recipe, fields: &[u8]) {
    let Ok((values, extra)) = recipe.decode(fields) else {
        return;
    };
    let need = recipe.fields_size();
    assert_eq!(values.len(), recipe.types.len());
    assert_eq!(extra, fields.len() - need);
    let bytes = recipe.encode(&values).expect("decoded values re-encode");
    assert_eq!(bytes, &fields[..need], "recipe round trip differs");
}

/// Every property of one input: panics (a failed assertion) where one does not hold. Returns
/// how many of its framed packages decoded (as a client or a server package), so a harness can
/// tell that its inputs reach past the framing.
pub fn check(data: &[u8]) -> usize {
    let Some((&split, stream)) = data.split_first() else {
        return 0;
    };
    let mut decoded = 0;
    let at = usize::from(split) % (stream.len() + 1);
    let whole = frame_whole(stream);
    let (first, second) = stream.split_at(at);
    assert_eq!(
        frame_split(first, second),
        whole,
        "framing depends on how the stream was split (at {at})"
    );

    for (kind, payload) in &whole.0 {
        let (kind, payload) = (*kind, payload.as_slice());
        if let Ok(p) = ClientPackage::decode(kind, payload) {
            decoded += 1;
            client_round_trip(kind, &p);
            if let ClientPackage::Data { fields, .. } = &p {
                recipe_round_trip(&INPUT_RECIPE, fields);
            }
        }
        if let Ok(p) = ServerPackage::decode(kind, payload) {
            decoded += 1;
            server_round_trip(kind, &p);
            if let ServerPackage::Data { fields, .. } = &p {
                recipe_round_trip(&OUTPUT_RECIPE, fields);
            }
        }
        // The raw payload too, whatever its type.
        recipe_round_trip(&OUTPUT_RECIPE, payload);
        recipe_round_trip(&INPUT_RECIPE, payload);
    }
    decoded
}
