//! SROS2 / DDS-Security: which enclave the node's participant is secured with, from ROS's
//! variables as rcl reads them, and the check of the enclave's files before DDS reads them.
//!
//! | input | meaning |
//! |---|---|
//! | `ROS_SECURITY_ENABLE` | `true` secures the participant; anything else (or unset) does not (rcl) |
//! | `ROS_SECURITY_STRATEGY` | `Enforce`: refuse to start without a valid enclave; `Permissive` or unset: without the enclave's files, warn and run unsecured (rcl). Any other value is refused (rcl would take it as Permissive) |
//! | `ROS_SECURITY_KEYSTORE` | the keystore directory (sros2's layout) |
//! | `ROS_SECURITY_ENCLAVE_OVERRIDE` | the enclave, over `--enclave` |
//! | `--ros-args --enclave ENCLAVE` | the enclave (default `/`), an absolute path such as `/thrust_allocator` |
//!
//! The enclave's directory is `$ROS_SECURITY_KEYSTORE/enclaves/<enclave>`, holding
//! [`ENCLAVE_FILES`]. Missing files are what `Permissive` forgives; a file that is there but
//! invalid (not a certificate, not signed by the CA, a key that is not the certificate's, an
//! S/MIME signature that does not verify) is refused under either strategy, naming the file
//! and the reason, as rmw refuses a participant it cannot secure.
//!
//! Without the cargo feature `security` the node has no DDS-Security: `Enforce` refuses to
//! start, saying to rebuild with `--features security`; `Permissive` warns and runs unsecured.

use std::path::{Path, PathBuf};

use super::error::NodeError;

/// The files of an enclave, as sros2 makes them and rmw_dds_common reads them.
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// ROS's security variables, literally (`None`: unset).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SecurityEnv {
    pub enable: Option<String>,
    pub strategy: Option<String>,
    pub keystore: Option<String>,
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// From the process environment.
    pub fn from_env() -> SecurityEnv {
        let var = |k: &str| std::env::var(k).ok();
        SecurityEnv {
            enable: var("ROS_SECURITY_ENABLE"),
            strategy: var("ROS_SECURITY_STRATEGY"),
            keystore: var("ROS_SECURITY_KEYSTORE"),
            enclave_override: var("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }
    }
}

/// `ROS_SECURITY_STRATEGY`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Strategy {
    Enforce,
    Permissive,
}

/// How the participant is made.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Security {
    /// No DDS-Security.
    #[default]
    Off,
    /// Secured with the files of `enclave`, in `dir`.
    Enclave { enclave: String, dir: PathBuf },
}

/// The outcome of [`resolve`]: the security to use, and what to warn about (a permissive
/// fall-back to an unsecured participant).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Decision {
    pub security: Security,
    pub warning: Option<String>,
}

/// Whether this build has DDS-Security (the cargo feature `security`).
pub const AVAILABLE: bool = cfg!(feature = "security");

/// The security of the node's participant, from `env` and `--enclave` (`args_enclave`),
/// with the enclave's files checked. `Err` is a refusal to start (exit 2).
pub fn resolve(env: &SecurityEnv, args_enclave: Option<&str>) -> Result<Decision, NodeError> {
    resolve_for(env, args_enclave, AVAILABLE, &check_files)
}

fn refuse(text: String) -> NodeError {
    NodeError::Security(text)
}

/// [`resolve`], with the build's `available` and the content check given (for tests).
fn resolve_for(
    env: &SecurityEnv,
    args_enclave: Option<&str>,
    available: bool,
    check: &dyn Fn(&Path) -> Result<(), String>,
) -> Result<Decision, NodeError> {
    if env.enable.as_deref() != Some("true") {
        return Ok(Decision::default());
    }
    let strategy = match env.strategy.as_deref() {
        Some("Enforce") => Strategy::Enforce,
        None | Some("") | Some("Permissive") => Strategy::Permissive,
        Some(other) => {
            return Err(refuse(format!(
                "ROS_SECURITY_STRATEGY '{other}' is neither Enforce nor Permissive (the values are case-sensitive)"
            )))
        }
    };
    let unsecured = |reason: String| {
        match strategy {
        Strategy::Enforce => Err(refuse(format!(
            "ROS_SECURITY_ENABLE=true and ROS_SECURITY_STRATEGY=Enforce, but {reason}"
        ))),
        Strategy::Permissive => Ok(Decision {
            security: Security::Off,
            warning: Some(format!(
                "ROS_SECURITY_ENABLE=true, but {reason}; ROS_SECURITY_STRATEGY is Permissive, so the node runs UNSECURED"
            )),
        }),
    }
    };
    if !available {
        return unsecured(
            "this thrust_allocator was built without DDS-Security: rebuild it with `cargo build --release --features security`"
                .into(),
        );
    }
    let (enclave, from) = match (env.enclave_override.as_deref(), args_enclave) {
        (Some(e), _) if !e.is_empty() => (e, "ROS_SECURITY_ENCLAVE_OVERRIDE"),
        (_, Some(e)) => (e, "--enclave"),
        _ => ("/", "the default enclave"),
    };
    check_enclave_name(enclave).map_err(|reason| refuse(format!("{from} '{enclave}' {reason}")))?;
    let keystore = match env.keystore.as_deref() {
        Some(k) if !k.is_empty() => PathBuf::from(k),
        _ => return unsecured("ROS_SECURITY_KEYSTORE is not set".into()),
    };
    let dir = keystore
        .join("enclaves")
        .join(enclave.trim_start_matches('/'));
    if !dir.is_dir() {
        return unsecured(format!(
            "the enclave {enclave} has no directory {} in ROS_SECURITY_KEYSTORE",
            dir.display()
        ));
    }
    for name in ENCLAVE_FILES {
        let path = dir.join(name);
        if let Err(e) = std::fs::metadata(&path) {
            return unsecured(format!("enclave {enclave}: {}: {e}", path.display()));
        }
    }
    check(&dir).map_err(|reason| refuse(format!("enclave {enclave}: {reason}")))?;
    Ok(Decision {
        security: Security::Enclave {
            enclave: enclave.to_string(),
            dir,
        },
        warning: None,
    })
}

/// rcl's enclave names: absolute, `/`-separated tokens of letters, digits and `_`, no
/// empty token, no trailing `/` (except `/` itself).
fn check_enclave_name(name: &str) -> Result<(), &'static str> {
    let Some(rest) = name.strip_prefix('/') else {
        return Err("is not absolute (it must start with '/')");
    };
    if rest.is_empty() {
        return Ok(());
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return Err("has an empty segment ('//' or a trailing '/')");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err("has a character other than letters, digits, '_' and '/'");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err("has a segment that starts with a digit");
        }
    }
    Ok(())
}

/// Checks the contents of the enclave's files in `dir`: each certificate and key parses, the
/// identity certificate is issued by the identity CA and holds the key's public half, and the
/// governance and permissions are S/MIME documents signed by the permissions CA. The error
/// names the file and the reason.
#[cfg(feature = "security")]
fn check_files(dir: &Path) -> Result<(), String> {
    use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
    use openssl::pkey::PKey;
    use openssl::stack::Stack;
    use openssl::x509::store::{X509Store, X509StoreBuilder};
    use openssl::x509::{X509StoreContext, X509};

    let read = |name: &str| {
        let path = dir.join(name);
        std::fs::read(&path)
            .map(|bytes| (path.clone(), bytes))
            .map_err(|e| format!("{}: {e}", path.display()))
    };
    let at = |path: &Path, reason: &dyn std::fmt::Display| format!("{}: {reason}", path.display());
    let certificate = |name: &str| {
        let (path, bytes) = read(name)?;
        X509::from_pem(&bytes)
            .map(|c| (path.clone(), c))
            .map_err(|e| at(&path, &format!("not a PEM X.509 certificate ({e})")))
    };
    let store = |ca: &X509| -> Result<X509Store, String> {
        let mut b = X509StoreBuilder::new().map_err(|e| e.to_string())?;
        b.add_cert(ca.clone()).map_err(|e| e.to_string())?;
        Ok(b.build())
    };
    let (_, identity_ca) = certificate("identity_ca.cert.pem")?;
    let (cert_path, cert) = certificate("cert.pem")?;
    let identity_store = store(&identity_ca)?;
    let chain = Stack::new().map_err(|e| e.to_string())?;
    let mut ctx = X509StoreContext::new().map_err(|e| e.to_string())?;
    let verdict = ctx
        .init(&identity_store, &cert, &chain, |c| {
            Ok(c.verify_cert()?.then_some(()).ok_or(c.error()))
        })
        .map_err(|e| at(&cert_path, &e))?;
    verdict.map_err(|e| {
        at(
            &cert_path,
            &format!("not valid as issued by identity_ca.cert.pem ({e})"),
        )
    })?;
    let (key_path, key_bytes) = read("key.pem")?;
    let key = PKey::private_key_from_pem(&key_bytes)
        .map_err(|e| at(&key_path, &format!("not a PEM private key ({e})")))?;
    // RustDDS 0.15.1 reads only unencrypted PKCS#8 (sros2's form), not "EC PRIVATE KEY".
    if !String::from_utf8_lossy(&key_bytes).contains("-----BEGIN PRIVATE KEY-----") {
        return Err(at(
            &key_path,
            &"is not an unencrypted PKCS#8 key (-----BEGIN PRIVATE KEY-----), the form sros2 writes and RustDDS reads",
        ));
    }
    let public = cert.public_key().map_err(|e| at(&cert_path, &e))?;
    if !public.public_eq(&key) {
        return Err(at(&key_path, &"is not the private key of cert.pem"));
    }
    let (_, permissions_ca) = certificate("permissions_ca.cert.pem")?;
    let permissions_store = store(&permissions_ca)?;
    for name in ["governance.p7s", "permissions.p7s"] {
        let (path, bytes) = read(name)?;
        let (pkcs7, content) = Pkcs7::from_smime(&bytes)
            .map_err(|e| at(&path, &format!("not an S/MIME signed document ({e})")))?;
        let certs = Stack::new().map_err(|e| e.to_string())?;
        pkcs7
            .verify(
                &certs,
                &permissions_store,
                content.as_deref(),
                None,
                Pkcs7Flags::empty(),
            )
            .map_err(|e| {
                at(
                    &path,
                    &format!("its signature does not verify against permissions_ca.cert.pem ({e})"),
                )
            })?;
    }
    Ok(())
}

#[cfg(not(feature = "security"))]
fn check_files(_dir: &Path) -> Result<(), String> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(enable: &str, strategy: &str, keystore: Option<&Path>) -> SecurityEnv {
        SecurityEnv {
            enable: Some(enable.into()),
            strategy: Some(strategy.into()),
            keystore: keystore.map(|k| k.display().to_string()),
            enclave_override: None,
        }
    }

    fn accept(_: &Path) -> Result<(), String> {
        Ok(())
    }

    /// A keystore with the enclave `/a` holding every file but `missing` (empty files: the
    /// content check is `accept`).
    fn keystore(tag: &str, missing: Option<&str>) -> PathBuf {
        let root = std::env::temp_dir().join(format!("rov-sec-unit-{tag}-{}", std::process::id()));
        let dir = root.join("enclaves/a");
        std::fs::create_dir_all(&dir).unwrap();
        for f in ENCLAVE_FILES {
            if Some(f) != missing {
                std::fs::write(dir.join(f), b"").unwrap();
            }
        }
        root
    }

    fn text(r: Result<Decision, NodeError>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn security_is_off_unless_ros_security_enable_is_true() {
        for value in [None, Some("false"), Some("1"), Some("TRUE")] {
            let e = SecurityEnv {
                enable: value.map(String::from),
                strategy: Some("Enforce".into()),
                ..SecurityEnv::default()
            };
            assert_eq!(
                resolve_for(&e, None, true, &accept).unwrap(),
                Decision::default()
            );
        }
    }

    #[test]
    fn enforce_without_the_feature_refuses_and_says_to_rebuild() {
        let t = text(resolve_for(
            &env("true", "Enforce", None),
            None,
            false,
            &accept,
        ));
        assert!(t.contains("--features security"), "{t}");
        assert!(t.contains("Enforce"), "{t}");
    }

    #[test]
    fn permissive_without_the_feature_warns_and_runs_unsecured() {
        let d = resolve_for(&env("true", "Permissive", None), None, false, &accept).unwrap();
        assert_eq!(d.security, Security::Off);
        assert!(d.warning.unwrap().contains("UNSECURED"));
    }

    #[test]
    fn an_unknown_strategy_is_refused() {
        let t = text(resolve_for(
            &env("true", "enforce", None),
            None,
            true,
            &accept,
        ));
        assert_eq!(
            t,
            "security: ROS_SECURITY_STRATEGY 'enforce' is neither Enforce nor Permissive (the values are case-sensitive)"
        );
    }

    #[test]
    fn enforce_without_a_keystore_refuses() {
        let t = text(resolve_for(
            &env("true", "Enforce", None),
            Some("/a"),
            true,
            &accept,
        ));
        assert!(t.ends_with("ROS_SECURITY_KEYSTORE is not set"), "{t}");
    }

    #[test]
    fn the_override_beats_the_enclave_argument() {
        let ks = keystore("override", None);
        let mut e = env("true", "Enforce", Some(&ks));
        e.enclave_override = Some("/a".into());
        let d = resolve_for(&e, Some("/b"), true, &accept).unwrap();
        assert_eq!(
            d.security,
            Security::Enclave {
                enclave: "/a".into(),
                dir: ks.join("enclaves/a")
            }
        );
        let t = text(resolve_for(
            &env("true", "Enforce", Some(&ks)),
            Some("/b"),
            true,
            &accept,
        ));
        assert!(t.contains("the enclave /b has no directory"), "{t}");
    }

    #[test]
    fn enforce_with_a_missing_file_refuses_naming_it() {
        let ks = keystore("missing", Some("permissions.p7s"));
        let t = text(resolve_for(
            &env("true", "Enforce", Some(&ks)),
            Some("/a"),
            true,
            &accept,
        ));
        let file = ks.join("enclaves/a/permissions.p7s");
        assert!(
            t.contains(&format!("enclave /a: {}: ", file.display())),
            "{t}"
        );
        assert!(t.contains("No such file"), "{t}");
    }

    #[test]
    fn permissive_with_a_missing_file_warns_and_runs_unsecured() {
        let ks = keystore("permissive", Some("key.pem"));
        let d = resolve_for(
            &env("true", "Permissive", Some(&ks)),
            Some("/a"),
            true,
            &accept,
        )
        .unwrap();
        assert_eq!(d.security, Security::Off);
        let w = d.warning.unwrap();
        assert!(w.contains("key.pem") && w.contains("UNSECURED"), "{w}");
    }

    #[test]
    fn an_invalid_file_is_refused_under_either_strategy() {
        let ks = keystore("invalid", None);
        let bad = |_: &Path| Err("cert.pem: not a PEM X.509 certificate".to_string());
        for strategy in ["Enforce", "Permissive"] {
            let t = text(resolve_for(
                &env("true", strategy, Some(&ks)),
                Some("/a"),
                true,
                &bad,
            ));
            assert_eq!(
                t,
                "security: enclave /a: cert.pem: not a PEM X.509 certificate"
            );
        }
    }

    #[test]
    fn enclave_names_are_checked_as_rcl_does() {
        assert!(check_enclave_name("/").is_ok());
        assert!(check_enclave_name("/a/b_2").is_ok());
        for bad in ["a", "/a/", "//a", "/a-b", "/2a", "/a/../b"] {
            assert!(check_enclave_name(bad).is_err(), "{bad}");
        }
    }
}
