//! contract/include/fjstack.h, the C view of the wire types for bridges in other languages:
//! generated from contract/src/messages.rs by cbindgen (the committed file must be what the
//! generator gives now; `FJSTACK_BLESS=1` rewrites it), and compiled by the system C and C++
//! compilers into a program whose sizes and field offsets must equal Rust's.

use fjstack_contract::messages::{self, services, *};
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::collections::BTreeMap;
use std::mem::{align_of, offset_of, size_of};
use std::path::{Path, PathBuf};
use std::process::Command;

fn header_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../contract/include/fjstack.h")
}

/// The payload types, in the order the header lists them.
const TYPES: [&str; 9] = [
    "SampleRef",
    "Header",
    "SensorSample",
    "TorqueSetpoint",
    "CurrentSetpoint",
    "SwitchCommand",
    "Control",
    "HistSummary",
    "RoleStats",
];

/// Service names, type names and service settings, which cbindgen does not see.
fn trailer() -> String {
    // SAFETY: type_name only returns the name given by #[type_name]; nothing is sent.
    let type_names = unsafe {
        [
            ("SENSOR_SAMPLE", SensorSample::type_name()),
            ("TORQUE_SETPOINT", TorqueSetpoint::type_name()),
            ("CURRENT_SETPOINT", CurrentSetpoint::type_name()),
            ("SWITCH_COMMAND", SwitchCommand::type_name()),
            ("CONTROL", Control::type_name()),
            ("ROLE_STATS", RoleStats::type_name()),
        ]
    };
    let mut t = String::from(
        "/* Services: \"fjstack/<stack-id>/<service>\"; iceoryx2 resource prefix \
         fjstack_RESOURCE_PREFIX \"<stack-id>_\". See docs/CONTRACT.md. */\n",
    );
    let svc = [
        ("SENSORS", services::SENSORS),
        ("TORQUE_SETPOINT", services::TORQUE_SETPOINT),
        ("CURRENT_SETPOINT", services::CURRENT_SETPOINT),
        ("SWITCH_COMMAND", services::SWITCH_COMMAND),
        ("CONTROL", services::CONTROL),
        ("TICK", services::TICK),
        ("DONE", services::DONE),
        ("STATS", services::STATS),
    ];
    for (k, v) in svc {
        t += &format!("#define fjstack_SERVICE_{k} \"{v}\"\n");
    }
    t += &format!(
        "#define fjstack_RESOURCE_PREFIX \"{}\"\n",
        services::RESOURCE_PREFIX
    );
    t += "\n/* iceoryx2 type names (the payload type's identity in a service). */\n";
    for (k, v) in type_names {
        t += &format!("#define fjstack_TYPE_NAME_{k} \"{v}\"\n");
    }
    t + "\n#endif /* FJSTACK_H */\n"
}

fn generate() -> String {
    let mut cfg = cbindgen::Config {
        language: cbindgen::Language::C,
        documentation: true,
        cpp_compat: true,
        usize_is_size_t: true,
        style: cbindgen::Style::Type,
        header: Some(
            "/* fjstack wire types, protocol version 3. Generated from \
             contract/src/messages.rs by cbindgen\n   (tests/tests/c_header.rs); do not edit. \
             Units and semantics: docs/CONTRACT.md. */\n#ifndef FJSTACK_H\n#define FJSTACK_H"
                .into(),
        ),
        trailer: Some(trailer()),
        no_includes: true,
        sys_includes: vec!["stdint.h".into()],
        ..Default::default()
    };
    cfg.export.include = TYPES
        .iter()
        .chain(&["RoleId", "ControlCommand"])
        .map(|s| s.to_string())
        .collect();
    cfg.export.prefix = Some("fjstack_".into());
    cfg.enumeration.prefix_with_name = true;
    // The modulation kinds live in a module too.
    for k in ["LEGS", "PWM"] {
        cfg.export
            .rename
            .insert(k.into(), format!("MODULATION_{k}"));
    }
    // The histogram slots live in a module: give them a name that says so.
    for k in [
        "WAKE_LATENESS",
        "COMPUTE",
        "PERIOD",
        "HOP_SENSORS",
        "HOP_UPSTREAM",
        "CASCADE_POSITION",
        "CASCADE_INNER",
        "COUNT",
    ] {
        cfg.export.rename.insert(k.into(), format!("HIST_{k}"));
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../contract/src/messages.rs");
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_config(cfg)
        .with_src(src)
        .generate()
        .expect("cbindgen parses messages.rs")
        .write(&mut out);
    String::from_utf8(out).expect("UTF-8 header")
}

#[test]
fn header_is_what_the_generator_gives() {
    let fresh = generate();
    if std::env::var_os("FJSTACK_BLESS").is_some() {
        std::fs::write(header_path(), &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(header_path()).unwrap_or_default();
    assert!(
        committed == fresh,
        "contract/include/fjstack.h is stale: run `FJSTACK_BLESS=1 cargo test --release -p \
         fjstack-tests --test c_header` and commit it"
    );
    assert_eq!(messages::PROTOCOL_VERSION, 3, "update the header's comment");
}

/// Rust's layout: (size, align, field offsets) per type.
fn rust_layout() -> BTreeMap<&'static str, (usize, usize, BTreeMap<&'static str, usize>)> {
    macro_rules! layout {
        ($($t:ident { $($f:ident),* }),*) => {
            BTreeMap::from([$((
                stringify!($t),
                (size_of::<$t>(), align_of::<$t>(),
                 BTreeMap::from([$((stringify!($f), offset_of!($t, $f))),*])),
            )),*])
        };
    }
    layout!(
        SampleRef { tick, stamp_ns },
        Header {
            protocol,
            role,
            seq,
            tick,
            stamp_ns,
            input,
            origin
        },
        SensorSample {
            header,
            t,
            q,
            dq,
            theta,
            dtheta,
            tau,
            dtau,
            ddtau,
            i_d,
            i_q,
            theta_e
        },
        TorqueSetpoint {
            header,
            sample_t,
            tau_d,
            saturated,
            _pad
        },
        CurrentSetpoint {
            header,
            i_q_ref,
            i_d_ref,
            tau_d_in,
            tau_ref
        },
        SwitchCommand {
            header,
            legs,
            modulation,
            _pad,
            tau_d_in,
            tau_ref,
            i_q_ref,
            duty
        },
        Control {
            header,
            command,
            _pad,
            epoch_ns,
            duration_s
        },
        HistSummary {
            p50,
            p90,
            p99,
            p999,
            max,
            count
        },
        RoleStats {
            header,
            cycles,
            skipped,
            deadline_misses,
            rejected_inputs,
            cpu_ns,
            watchdog_trips,
            fault_ns,
            safe_state_ns,
            last,
            end,
            hists
        }
    )
}

/// The fields of each struct in the header, read from its `typedef struct { ... } name;`.
fn header_fields(header: &str) -> BTreeMap<String, Vec<String>> {
    let mut out = BTreeMap::new();
    for block in header.split("typedef struct {").skip(1) {
        let (body, rest) = block.split_once('}').expect("struct body");
        let name = rest.trim_start().split(';').next().unwrap().trim();
        let fields = body
            .lines()
            .map(str::trim)
            .filter(|l| l.ends_with(';') && !l.starts_with('*') && !l.starts_with('/'))
            .map(|l| {
                let decl = l.trim_end_matches(';').split('[').next().unwrap();
                decl.split_whitespace().last().unwrap().to_owned()
            })
            .collect();
        out.insert(name.trim_start_matches("fjstack_").to_owned(), fields);
    }
    out
}

/// Compiles a program printing each struct's size, alignment and field offsets with
/// `compiler` and returns its output, parsed.
fn c_layout(compiler: &str, lang: &str, fields: &BTreeMap<String, Vec<String>>) -> Vec<String> {
    let dir = std::env::temp_dir().join(format!("fjstack-cheader-{}-{lang}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut prog = format!(
        "#include <stdio.h>\n#include <stddef.h>\n#include \"{}\"\nint main(void) {{\n",
        header_path().display()
    );
    for (t, fs) in fields {
        prog += &format!(
            "  printf(\"{t} size %zu align %zu\\n\", sizeof(fjstack_{t}), _Alignof(fjstack_{t}));\n"
        );
        for f in fs {
            prog += &format!("  printf(\"{t}.{f} %zu\\n\", offsetof(fjstack_{t}, {f}));\n");
        }
    }
    prog += "  return 0;\n}\n";
    let (src, exe) = (dir.join(format!("layout.{lang}")), dir.join("layout"));
    std::fs::write(
        &src,
        prog.replace("_Alignof", if lang == "c" { "_Alignof" } else { "alignof" }),
    )
    .unwrap();
    let std_flag = if lang == "c" {
        "-std=c11"
    } else {
        "-std=c++17"
    };
    let o = Command::new(compiler)
        .args([std_flag, "-Wall", "-Wextra", "-Werror", "-o"])
        .arg(&exe)
        .arg(&src)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} (a C compiler is needed to link Rust too): {e}"));
    assert!(
        o.status.success(),
        "{compiler} rejects the header:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    String::from_utf8(run.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn header_layout_equals_rust_layout() {
    let header = std::fs::read_to_string(header_path()).expect("contract/include/fjstack.h");
    let fields = header_fields(&header);
    let rust = rust_layout();
    let names: Vec<&str> = fields.keys().map(String::as_str).collect();
    let mut want: Vec<&str> = TYPES.to_vec();
    want.sort();
    assert_eq!(names, want, "structs in the header");
    let mut expected = Vec::new();
    for (t, fs) in &fields {
        let (size, align, offsets) = &rust[t.as_str()];
        let rust_fields: Vec<&str> = {
            let mut v: Vec<_> = offsets.iter().collect();
            v.sort_by_key(|(_, o)| **o);
            v.into_iter().map(|(f, _)| *f).collect()
        };
        assert_eq!(fs, &rust_fields, "{t}: fields in order");
        expected.push(format!("{t} size {size} align {align}"));
        for f in fs {
            expected.push(format!("{t}.{f} {}", offsets[f.as_str()]));
        }
    }
    assert_eq!(c_layout("cc", "c", &fields), expected, "C layout");
    assert_eq!(c_layout("c++", "cpp", &fields), expected, "C++ layout");
}

#[test]
fn contract_page_documents_every_field() {
    let header = std::fs::read_to_string(header_path()).expect("contract/include/fjstack.h");
    let page =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/CONTRACT.md"))
            .expect("docs/CONTRACT.md");
    for (t, fields) in header_fields(&header) {
        // A payload's own section if it has one, else the page.
        let section = page
            .split_once(&format!("### `{t}`"))
            .map_or(page.as_str(), |(_, rest)| {
                rest.split("\n### ").next().unwrap_or(rest)
            });
        for f in fields {
            assert!(
                section.contains(&format!("`{f}`")),
                "docs/CONTRACT.md does not document {t}.{f}"
            );
        }
    }
}
