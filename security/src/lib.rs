//! SROS2-style DDS Security keystores for the kohonav nodes, since `ros2 security` is not
//! installable here: one CA (identity and permissions CA alike, as SROS2's default), a signed
//! governance document, and per node an enclave with its identity certificate and a signed
//! permissions document granting exactly the topics that node uses.
//!
//! The layout is SROS2's, so rustdds (`DomainParticipantSecurityConfigFiles::
//! with_ros_default_names`) and rcl read it as they read a `ros2 security` keystore:
//!
//! ```text
//! DIR/public/ca.cert.pem           identity_ca.cert.pem, permissions_ca.cert.pem -> ca.cert.pem
//! DIR/private/ca.key.pem           identity_ca.key.pem, permissions_ca.key.pem -> ca.key.pem
//! DIR/enclaves/governance.{xml,p7s}
//! DIR/enclaves/<enclave>/{cert.pem, key.pem, permissions.xml, permissions.p7s,
//!                         governance.p7s, identity_ca.cert.pem, permissions_ca.cert.pem}
//! ```
//!
//! Keys are ECDSA P-256, unencrypted PKCS#8 PEM (mode 0600), signatures SHA-256; the XML
//! documents are signed as `openssl smime -sign -text` signs them (detached multipart/signed),
//! the form rustdds's S/MIME parser expects.

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::os::unix::fs::{OpenOptionsExt, symlink};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// The date type of [`EnclaveOptions`].
pub use chrono::NaiveDate;
use chrono::{DateTime, Days, NaiveTime, Utc};
use kohonav_protocol::topics;
use openssl::asn1::{Asn1Integer, Asn1Time};
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::error::ErrorStack;
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::{BasicConstraints, KeyUsage};
use openssl::x509::store::X509StoreBuilder;
use openssl::x509::{X509, X509Name, X509NameRef, X509VerifyResult};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("openssl: {what}: {source}")]
    Openssl {
        what: &'static str,
        source: ErrorStack,
    },
    #[error("{} already holds a keystore", .0.display())]
    KeystoreExists(PathBuf),
    #[error("{} is not a keystore (no {})", .0.display(), .1)]
    NotAKeystore(PathBuf, &'static str),
    #[error("{} already holds an enclave", .0.display())]
    EnclaveExists(PathBuf),
    #[error("bad enclave name '{0}': {1}")]
    BadEnclave(String, &'static str),
    #[error("unknown role '{0}' (simulator, controller, recorder, replay, none)")]
    UnknownRole(String),
    #[error("--exclude {0}: not a protocol topic")]
    UnknownTopic(String),
    #[error("bad namespace '{0}'")]
    BadNamespace(String),
    #[error("bad validity: not after {not_after} is not later than not before {not_before}")]
    BadValidity {
        not_before: DateTime<Utc>,
        not_after: DateTime<Utc>,
    },
    #[error("{}: missing", .0.display())]
    Missing(PathBuf),
    #[error("{}: signature does not verify against the permissions CA: {why}", file.display())]
    Signature { file: PathBuf, why: String },
    #[error("{}: certificate is not issued by the identity CA: {why}", file.display())]
    Chain { file: PathBuf, why: String },
    #[error("{}: expired on {not_after}", file.display())]
    Expired { file: PathBuf, not_after: String },
    #[error("{}: not valid before {not_before}", file.display())]
    NotYetValid { file: PathBuf, not_before: String },
    #[error("{}: {why}", file.display())]
    Grant { file: PathBuf, why: String },
    #[error("{}: not the private key of cert.pem", .0.display())]
    KeyMismatch(PathBuf),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

fn ssl(what: &'static str) -> impl FnOnce(ErrorStack) -> Error {
    move |source| Error::Openssl { what, source }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_owned(),
        source,
    }
}

/// The part of the stack an enclave's node plays: what its permissions grant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Simulator,
    Controller,
    Recorder,
    Replay,
    /// Only the ROS infrastructure of a node (a participant that may not touch the robot).
    None,
}

impl FromStr for Role {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            topics::NODE_SIMULATOR => Role::Simulator,
            topics::NODE_CONTROLLER => Role::Controller,
            topics::NODE_RECORDER => Role::Recorder,
            topics::NODE_REPLAY => Role::Replay,
            "none" => Role::None,
            _ => return Err(Error::UnknownRole(s.to_owned())),
        })
    }
}

impl Role {
    /// Protocol topics (no namespace) the role's node publishes and subscribes to.
    fn topics(self) -> (Vec<&'static str>, Vec<&'static str>) {
        use topics::*;
        let all = || ALL.iter().map(|t| t.path).collect::<Vec<_>>();
        match self {
            Role::Simulator => {
                let mut publish: Vec<&str> = SENSORS.iter().map(|t| t.path).collect();
                publish.extend([OUTCOME.path, POSE.path, MAP.path, TARGETS.path]);
                publish.extend([SENSOR_RAYS.path, BEACON.path]);
                (publish, vec![CMD_MOVE.path, BEACON.path])
            }
            Role::Controller => {
                let mut subscribe: Vec<&str> = SENSORS.iter().map(|t| t.path).collect();
                subscribe.extend([OUTCOME.path, BEACON.path]);
                (vec![CMD_MOVE.path, BEACON.path], subscribe)
            }
            Role::Recorder => (vec![], all()),
            // --compare reads the moves of a live controller; every node reads beacons.
            Role::Replay => (all(), vec![CMD_MOVE.path, BEACON.path]),
            Role::None => (vec![], vec![]),
        }
    }
}

/// The DDS topic names one enclave may publish and subscribe to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grant {
    pub publish: Vec<String>,
    pub subscribe: Vec<String>,
}

/// The six rcl_interfaces parameter services every kohonav node serves.
const PARAMETER_SERVICES: [&str; 6] = [
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
];

/// `""` or `/a/b` from `/a/b`, `a/b/` or `/`.
fn normalize_namespace(ns: &str) -> Result<String> {
    let trimmed = ns.trim_matches('/');
    if trimmed.is_empty() {
        return Ok(String::new());
    }
    let ok = trimmed.split('/').all(|c| {
        !c.is_empty()
            && c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
            && !c.starts_with(|ch: char| ch.is_ascii_digit())
    });
    if !ok {
        return Err(Error::BadNamespace(ns.to_owned()));
    }
    Ok(format!("/{trimmed}"))
}

impl Grant {
    /// What node `node` in `namespace` playing `role` may use: the role's protocol topics
    /// (less `exclude`, protocol paths like `/robot/cmd_move`) as DDS names `rt/<ns>/...`, and
    /// the ROS infrastructure ros2-client and kohonav create for every node.
    pub fn new(role: Role, node: &str, namespace: &str, exclude: &[String]) -> Result<Grant> {
        let ns = normalize_namespace(namespace)?;
        let mut excluded = Vec::new();
        for e in exclude {
            let spec = topics::find(e).ok_or_else(|| Error::UnknownTopic(e.clone()))?;
            excluded.push(spec.path);
        }
        let (publish, subscribe) = role.topics();
        let dds = |paths: Vec<&str>| -> Vec<String> {
            paths
                .into_iter()
                .filter(|p| !excluded.contains(p))
                .map(|p| format!("rt{ns}{p}"))
                .collect()
        };
        let mut grant = Grant {
            publish: dds(publish),
            subscribe: dds(subscribe),
        };
        // ros2-client: the context's ros_discovery_info writer and each node's reader; the
        // parameter_events writer; kohonav's own /rosout writer.
        for (publish, topic) in [
            (true, "ros_discovery_info"),
            (false, "ros_discovery_info"),
            (true, "rt/rosout"),
            (true, "rt/parameter_events"),
        ] {
            let list = if publish {
                &mut grant.publish
            } else {
                &mut grant.subscribe
            };
            list.push(topic.to_owned());
        }
        for service in PARAMETER_SERVICES {
            grant
                .subscribe
                .push(format!("rq{ns}/{node}/{service}Request"));
            grant.publish.push(format!("rr{ns}/{node}/{service}Reply"));
        }
        Ok(grant)
    }
}

/// How `create_enclave` makes an enclave.
#[derive(Debug, Clone, Default)]
pub struct EnclaveOptions {
    /// Defaults to the enclave's last path component.
    pub role: Option<Role>,
    /// The ROS namespace the node runs in (`""` for none).
    pub namespace: String,
    /// Protocol topics the grant leaves out although the role uses them.
    pub exclude: Vec<String>,
    /// First day of validity (00:00 UTC); default today, or a year before `not_after` if that
    /// is in the past (an expired enclave for tests).
    pub not_before: Option<NaiveDate>,
    /// Last day of validity (until 23:59:59 UTC); default ten years after today.
    pub not_after: Option<NaiveDate>,
}

/// What `verify_enclave` found valid.
#[derive(Debug, Clone)]
pub struct Enclave {
    pub dir: PathBuf,
    /// The certificate's subject, e.g. `CN=/kohonav/simulator`.
    pub subject: String,
    /// The grant's validity.
    pub not_before: DateTime<Utc>,
    pub not_after: DateTime<Utc>,
}

const DOMAIN_MAX: u16 = 232;

/// The governance document: every topic of domains 0..=232 encrypted with origin
/// authentication and access controlled, discovery and liveliness encrypted, RTPS messages
/// signed, unauthenticated participants refused.
pub fn governance_xml() -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range>
          <min>0</min>
          <max>{DOMAIN_MAX}</max>
        </id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT_WITH_ORIGIN_AUTHENTICATION</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

const XSD_DATE: &str = "%Y-%m-%dT%H:%M:%SZ";

/// The permissions document of one enclave: `grant` for `subject` within the validity, on
/// domains 0..=232, everything else denied.
pub fn permissions_xml(
    subject: &str,
    not_before: DateTime<Utc>,
    not_after: DateTime<Utc>,
    grant: &Grant,
) -> String {
    let mut rule = String::new();
    for (kind, list) in [("publish", &grant.publish), ("subscribe", &grant.subscribe)] {
        if list.is_empty() {
            continue;
        }
        let _ = writeln!(rule, "        <{kind}>\n          <topics>");
        for t in list {
            let _ = writeln!(rule, "            <topic>{t}</topic>");
        }
        let _ = writeln!(rule, "          </topics>\n        </{kind}>");
    }
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="{subject}">
      <subject_name>{subject}</subject_name>
      <validity>
        <not_before>{}</not_before>
        <not_after>{}</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range>
            <min>0</min>
            <max>{DOMAIN_MAX}</max>
          </id_range>
        </domains>
{rule}      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        not_before.format(XSD_DATE),
        not_after.format(XSD_DATE),
    )
}

fn write_new(path: &Path, bytes: &[u8], mode: u32) -> Result<()> {
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))
}

fn link(target: &str, at: &Path) -> Result<()> {
    symlink(target, at).map_err(io(at))
}

fn read(path: &Path) -> Result<Vec<u8>> {
    fs::read(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            Error::Missing(path.to_owned())
        } else {
            Error::Io {
                path: path.to_owned(),
                source: e,
            }
        }
    })
}

fn new_key() -> Result<PKey<Private>> {
    let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1).map_err(ssl("P-256 group"))?;
    let key = EcKey::generate(&group).map_err(ssl("EC key"))?;
    PKey::from_ec_key(key).map_err(ssl("EC key"))
}

fn cn(name: &str) -> Result<X509Name> {
    let mut b = X509Name::builder().map_err(ssl("name"))?;
    b.append_entry_by_nid(Nid::COMMONNAME, name)
        .map_err(ssl("name"))?;
    Ok(b.build())
}

/// A certificate for `subject`'s `key`, signed by `issuer` (self-signed if none).
fn certificate(
    subject: &X509Name,
    key: &PKey<Private>,
    issuer: Option<(&X509, &PKey<Private>)>,
    validity: (DateTime<Utc>, DateTime<Utc>),
) -> Result<X509> {
    let e = ssl("certificate");
    let mut b = X509::builder().map_err(e)?;
    b.set_version(2).map_err(ssl("certificate"))?;
    let mut serial = BigNum::new().map_err(ssl("serial"))?;
    serial
        .rand(127, MsbOption::ONE, false)
        .map_err(ssl("serial"))?;
    let serial = Asn1Integer::from_bn(&serial).map_err(ssl("serial"))?;
    b.set_serial_number(&serial).map_err(ssl("serial"))?;
    b.set_subject_name(subject).map_err(ssl("certificate"))?;
    b.set_pubkey(key).map_err(ssl("certificate"))?;
    let from = Asn1Time::from_unix(validity.0.timestamp()).map_err(ssl("validity"))?;
    let until = Asn1Time::from_unix(validity.1.timestamp()).map_err(ssl("validity"))?;
    b.set_not_before(&from).map_err(ssl("validity"))?;
    b.set_not_after(&until).map_err(ssl("validity"))?;
    let (issuer_name, signer) = match issuer {
        Some((cert, key)) => (cert.subject_name(), key),
        None => (subject.as_ref(), key),
    };
    b.set_issuer_name(issuer_name).map_err(ssl("certificate"))?;
    if issuer.is_none() {
        let ca = BasicConstraints::new()
            .critical()
            .ca()
            .build()
            .map_err(ssl("extension"))?;
        // digitalSignature too: the permissions CA signs the S/MIME documents itself, and
        // OpenSSL's S/MIME verification refuses a signer without it.
        let usage = KeyUsage::new()
            .critical()
            .key_cert_sign()
            .crl_sign()
            .digital_signature()
            .build()
            .map_err(ssl("extension"))?;
        b.append_extension(ca).map_err(ssl("extension"))?;
        b.append_extension(usage).map_err(ssl("extension"))?;
    } else {
        let leaf = BasicConstraints::new()
            .critical()
            .build()
            .map_err(ssl("extension"))?;
        let usage = KeyUsage::new()
            .critical()
            .digital_signature()
            .build()
            .map_err(ssl("extension"))?;
        b.append_extension(leaf).map_err(ssl("extension"))?;
        b.append_extension(usage).map_err(ssl("extension"))?;
    }
    b.sign(signer, MessageDigest::sha256())
        .map_err(ssl("signing the certificate"))?;
    Ok(b.build())
}

/// `data` signed by the permissions CA as `openssl smime -sign -text` signs it.
fn smime_sign(data: &[u8], cert: &X509, key: &PKey<Private>) -> Result<Vec<u8>> {
    let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
    let certs = Stack::new().map_err(ssl("S/MIME"))?;
    let p7 = Pkcs7::sign(cert, key, &certs, data, flags).map_err(ssl("S/MIME signing"))?;
    p7.to_smime(data, flags).map_err(ssl("S/MIME signing"))
}

const CA_CN: &str = "kohonav CA";
const CA_YEARS: u64 = 10;

fn start_of(day: NaiveDate) -> DateTime<Utc> {
    day.and_time(NaiveTime::MIN).and_utc()
}

fn today() -> NaiveDate {
    Utc::now().date_naive()
}

fn years_after(day: NaiveDate, years: u64) -> NaiveDate {
    // 365 days a year is enough precision for a default; never out of range here.
    day.checked_add_days(Days::new(365 * years)).unwrap_or(day)
}

fn pem_x509(path: &Path) -> Result<X509> {
    X509::from_pem(&read(path)?).map_err(|e| Error::Chain {
        file: path.to_owned(),
        why: format!("not a PEM certificate: {e}"),
    })
}

fn pem_key(path: &Path) -> Result<PKey<Private>> {
    PKey::private_key_from_pem(&read(path)?).map_err(ssl("reading a private key"))
}

/// Creates the keystore in `dir` (created if missing): the CA and the signed governance.
/// Refuses a `dir` that already holds a keystore.
pub fn create_keystore(dir: &Path) -> Result<()> {
    let public = dir.join("public");
    let private = dir.join("private");
    let enclaves = dir.join("enclaves");
    for held in [
        public.join("ca.cert.pem"),
        private.join("ca.key.pem"),
        enclaves.join("governance.p7s"),
    ] {
        if held.symlink_metadata().is_ok() {
            return Err(Error::KeystoreExists(dir.to_owned()));
        }
    }
    for d in [&public, &private, &enclaves] {
        fs::create_dir_all(d).map_err(io(d))?;
    }
    let key = new_key()?;
    let from = start_of(today());
    let until = start_of(years_after(today(), CA_YEARS));
    let cert = certificate(&cn(CA_CN)?, &key, None, (from, until))?;
    let key_pem = key
        .private_key_to_pem_pkcs8()
        .map_err(ssl("writing the CA key"))?;
    write_new(&private.join("ca.key.pem"), &key_pem, 0o600)?;
    let cert_pem = cert.to_pem().map_err(ssl("writing the CA certificate"))?;
    write_new(&public.join("ca.cert.pem"), &cert_pem, 0o644)?;
    for role in ["identity_ca", "permissions_ca"] {
        link("ca.cert.pem", &public.join(format!("{role}.cert.pem")))?;
        link("ca.key.pem", &private.join(format!("{role}.key.pem")))?;
    }
    let governance = governance_xml();
    write_new(
        &enclaves.join("governance.xml"),
        governance.as_bytes(),
        0o644,
    )?;
    let signed = smime_sign(governance.as_bytes(), &cert, &key)?;
    write_new(&enclaves.join("governance.p7s"), &signed, 0o644)
}

/// The components of an enclave name like `/kohonav/simulator`.
fn enclave_components(name: &str) -> Result<Vec<&str>> {
    let bad = |why| Error::BadEnclave(name.to_owned(), why);
    let rest = name
        .strip_prefix('/')
        .ok_or_else(|| bad("must start with /"))?;
    let parts: Vec<&str> = rest.split('/').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(bad("empty path component"));
    }
    if !parts
        .iter()
        .all(|p| p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
    {
        return Err(bad("only letters, digits and _ in a component"));
    }
    Ok(parts)
}

/// Creates enclave `name` (e.g. `/kohonav/simulator`) in the keystore at `keystore` and
/// returns its directory.
pub fn create_enclave(keystore: &Path, name: &str, options: &EnclaveOptions) -> Result<PathBuf> {
    let parts = enclave_components(name)?;
    let node = parts.last().copied().unwrap_or_default();
    let role = match options.role {
        Some(r) => r,
        None => node.parse()?,
    };
    let grant = Grant::new(role, node, &options.namespace, &options.exclude)?;

    let today = today();
    let last_day = options.not_after.unwrap_or(years_after(today, CA_YEARS));
    let first_day = options.not_before.unwrap_or(if last_day < today {
        last_day
            .checked_sub_days(Days::new(365))
            .unwrap_or(last_day)
    } else {
        today
    });
    let not_before = start_of(first_day);
    let not_after = start_of(last_day) + chrono::Duration::seconds(86_399);
    if not_after <= not_before {
        return Err(Error::BadValidity {
            not_before,
            not_after,
        });
    }

    let public = keystore.join("public");
    let private = keystore.join("private");
    let governance = keystore.join("enclaves").join("governance.p7s");
    for (path, what) in [
        (
            public.join("identity_ca.cert.pem"),
            "public/identity_ca.cert.pem",
        ),
        (governance.clone(), "enclaves/governance.p7s"),
    ] {
        if !path.exists() {
            return Err(Error::NotAKeystore(keystore.to_owned(), what));
        }
    }
    let identity_ca = pem_x509(&public.join("identity_ca.cert.pem"))?;
    let identity_key = pem_key(&private.join("identity_ca.key.pem"))?;
    let permissions_ca = pem_x509(&public.join("permissions_ca.cert.pem"))?;
    let permissions_key = pem_key(&private.join("permissions_ca.key.pem"))?;

    let dir = parts
        .iter()
        .fold(keystore.join("enclaves"), |d, p| d.join(p));
    if dir.join("cert.pem").symlink_metadata().is_ok() {
        return Err(Error::EnclaveExists(dir));
    }
    fs::create_dir_all(&dir).map_err(io(&dir))?;

    let subject = format!("CN={name}");
    let key = new_key()?;
    let cert = certificate(
        &cn(name)?,
        &key,
        Some((&identity_ca, &identity_key)),
        (not_before, not_after),
    )?;
    let key_pem = key
        .private_key_to_pem_pkcs8()
        .map_err(ssl("writing the key"))?;
    write_new(&dir.join("key.pem"), &key_pem, 0o600)?;
    let cert_pem = cert.to_pem().map_err(ssl("writing the certificate"))?;
    write_new(&dir.join("cert.pem"), &cert_pem, 0o644)?;
    let permissions = permissions_xml(&subject, not_before, not_after, &grant);
    write_new(&dir.join("permissions.xml"), permissions.as_bytes(), 0o644)?;
    let signed = smime_sign(permissions.as_bytes(), &permissions_ca, &permissions_key)?;
    write_new(&dir.join("permissions.p7s"), &signed, 0o644)?;

    // Relative links, as SROS2: the keystore can move.
    let up = "../".repeat(parts.len());
    link(&format!("{up}governance.p7s"), &dir.join("governance.p7s"))?;
    for ca in ["identity_ca", "permissions_ca"] {
        link(
            &format!("{up}../public/{ca}.cert.pem"),
            &dir.join(format!("{ca}.cert.pem")),
        )?;
    }
    Ok(dir)
}

/// `CN=...,O=...` of a certificate name, in its own order.
fn subject_string(name: &X509NameRef) -> String {
    name.entries()
        .map(|e| {
            let key = e.object().nid().short_name().unwrap_or("?");
            let value = e.data().to_string().unwrap_or_default();
            format!("{key}={value}")
        })
        .collect::<Vec<_>>()
        .join(",")
}

/// The document signed in the S/MIME `file`, verified against `ca`.
fn smime_verify(file: &Path, ca: &X509) -> Result<Vec<u8>> {
    let bytes = read(file)?;
    let fail = |why: String| Error::Signature {
        file: file.to_owned(),
        why,
    };
    let (p7, content) = Pkcs7::from_smime(&bytes).map_err(|e| fail(format!("not S/MIME: {e}")))?;
    let content = content.ok_or_else(|| fail("no detached content".to_owned()))?;
    let mut store = X509StoreBuilder::new().map_err(ssl("store"))?;
    store.add_cert(ca.clone()).map_err(ssl("store"))?;
    let store = store.build();
    let certs = Stack::new().map_err(ssl("store"))?;
    let mut out = Vec::new();
    p7.verify(
        &certs,
        &store,
        Some(&content),
        Some(&mut out),
        Pkcs7Flags::TEXT,
    )
    .map_err(|e| fail(e.to_string()))?;
    Ok(out)
}

/// The text of the first `<tag>...</tag>` in `xml`.
fn element<'a>(xml: &'a str, tag: &str) -> Option<&'a str> {
    let open = format!("<{tag}>");
    let start = xml.find(&open)? + open.len();
    let end = start + xml[start..].find(&format!("</{tag}>"))?;
    Some(xml[start..end].trim())
}

fn check_validity(
    file: &Path,
    not_before: impl Fn() -> Result<bool>,
    shown: (String, String),
    expired: bool,
) -> Result<()> {
    if expired {
        return Err(Error::Expired {
            file: file.to_owned(),
            not_after: shown.1,
        });
    }
    if not_before()? {
        return Err(Error::NotYetValid {
            file: file.to_owned(),
            not_before: shown.0,
        });
    }
    Ok(())
}

/// Checks the enclave in `dir` as a secured node needs it now: the six files are there, the
/// certificate is issued by the identity CA and valid now, governance.p7s and permissions.p7s
/// are signed by the permissions CA, and the grant is for the certificate's subject and valid
/// now. Each failure is its own [`Error`] naming the file.
pub fn verify_enclave(dir: &Path) -> Result<Enclave> {
    let file = |name: &str| dir.join(name);
    let names = [
        "cert.pem",
        "key.pem",
        "identity_ca.cert.pem",
        "permissions_ca.cert.pem",
        "governance.p7s",
        "permissions.p7s",
    ];
    for name in names {
        if !file(name).exists() {
            return Err(Error::Missing(file(name)));
        }
    }
    let cert_file = file("cert.pem");
    let cert = pem_x509(&cert_file)?;
    let identity_ca = pem_x509(&file("identity_ca.cert.pem"))?;
    let permissions_ca = pem_x509(&file("permissions_ca.cert.pem"))?;
    let chain = |why: String| Error::Chain {
        file: cert_file.clone(),
        why,
    };
    let issued = identity_ca.issued(&cert);
    if issued != X509VerifyResult::OK {
        return Err(chain(issued.error_string().to_owned()));
    }
    let ca_key = identity_ca.public_key().map_err(ssl("identity CA key"))?;
    if !cert.verify(&ca_key).map_err(ssl("certificate signature"))? {
        return Err(chain("bad signature".to_owned()));
    }
    let key = pem_key(&file("key.pem"))?;
    if !cert
        .public_key()
        .map_err(ssl("certificate key"))?
        .public_eq(&key)
    {
        return Err(Error::KeyMismatch(file("key.pem")));
    }
    let now = Asn1Time::days_from_now(0).map_err(ssl("time"))?;
    let later = |t: &openssl::asn1::Asn1TimeRef| -> Result<bool> {
        Ok(t.compare(&now).map_err(ssl("time"))? == std::cmp::Ordering::Greater)
    };
    check_validity(
        &cert_file,
        || later(cert.not_before()),
        (cert.not_before().to_string(), cert.not_after().to_string()),
        !later(cert.not_after())?,
    )?;

    smime_verify(&file("governance.p7s"), &permissions_ca)?;
    let permissions_file = file("permissions.p7s");
    let signed = smime_verify(&permissions_file, &permissions_ca)?;
    let xml = String::from_utf8_lossy(&signed);
    let grant_error = |why: String| Error::Grant {
        file: permissions_file.clone(),
        why,
    };
    let subject = subject_string(cert.subject_name());
    let granted =
        element(&xml, "subject_name").ok_or_else(|| grant_error("no <subject_name>".to_owned()))?;
    if granted != subject {
        return Err(grant_error(format!(
            "grant is for '{granted}', the certificate is '{subject}'"
        )));
    }
    let date = |tag: &str| -> Result<DateTime<Utc>> {
        let text = element(&xml, tag).ok_or_else(|| grant_error(format!("no <{tag}>")))?;
        DateTime::parse_from_rfc3339(text)
            .map(|d| d.with_timezone(&Utc))
            .map_err(|e| grant_error(format!("<{tag}> {text}: {e}")))
    };
    let (not_before, not_after) = (date("not_before")?, date("not_after")?);
    let now = Utc::now();
    check_validity(
        &permissions_file,
        || Ok(not_before > now),
        (not_before.to_string(), not_after.to_string()),
        not_after <= now,
    )?;
    Ok(Enclave {
        dir: dir.to_owned(),
        subject,
        not_before,
        not_after,
    })
}

#[cfg(test)]
mod tests;
