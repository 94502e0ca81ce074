//! `kohonav security`: SROS2-style keystores for the secured node stack (kohonav_security),
//! since `ros2 security` is not installable here.

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;
use kohonav_security::{EnclaveOptions, NaiveDate, Role};

#[derive(Subcommand)]
pub enum SecurityCommand {
    /// A new keystore in DIR: the CA (identity and permissions CA, ECDSA P-256) and the signed
    /// governance (every topic encrypted, unauthenticated participants refused).
    CreateKeystore {
        /// Created if missing; refused if it already holds a keystore.
        dir: PathBuf,
    },
    /// A node's enclave in the keystore DIR: key, certificate (CN=ENCLAVE) and signed
    /// permissions granting exactly the topics of the role, plus the ROS infrastructure.
    CreateEnclave {
        dir: PathBuf,
        /// The enclave name, e.g. /kohonav/simulator.
        enclave: String,
        /// simulator, controller, recorder, replay or none [default: ENCLAVE's last component].
        #[arg(long, value_parser = parse_role)]
        role: Option<Role>,
        /// The ROS namespace the node runs in.
        #[arg(long, default_value = "")]
        namespace: String,
        /// A protocol topic to leave out of the grant (e.g. /robot/cmd_move); repeatable.
        #[arg(long, value_name = "TOPIC")]
        exclude: Vec<String>,
        /// First day of validity, YYYY-MM-DD (00:00 UTC) [default: today].
        #[arg(long, value_parser = parse_date, value_name = "YYYY-MM-DD")]
        not_before: Option<NaiveDate>,
        /// Last day of validity, YYYY-MM-DD (until 23:59:59 UTC) [default: in 10 years];
        /// a past date makes an expired enclave.
        #[arg(long, value_parser = parse_date, value_name = "YYYY-MM-DD")]
        not_after: Option<NaiveDate>,
    },
    /// Check an enclave directory as a secured node needs it now (chain, signatures, validity).
    VerifyEnclave { dir: PathBuf },
}

fn parse_role(s: &str) -> Result<Role, String> {
    s.parse()
        .map_err(|e: kohonav_security::Error| e.to_string())
}

fn parse_date(s: &str) -> Result<NaiveDate, String> {
    NaiveDate::parse_from_str(s, "%Y-%m-%d").map_err(|e| format!("not YYYY-MM-DD: {e}"))
}

pub fn run(what: SecurityCommand) -> anyhow::Result<()> {
    match what {
        SecurityCommand::CreateKeystore { dir } => {
            kohonav_security::create_keystore(&dir)
                .with_context(|| format!("creating keystore {}", dir.display()))?;
            println!("keystore {}", dir.display());
        }
        SecurityCommand::CreateEnclave {
            dir,
            enclave,
            role,
            namespace,
            exclude,
            not_before,
            not_after,
        } => {
            let options = EnclaveOptions {
                role,
                namespace,
                exclude,
                not_before,
                not_after,
            };
            let made = kohonav_security::create_enclave(&dir, &enclave, &options)
                .with_context(|| format!("creating enclave {enclave}"))?;
            println!("enclave {}", made.display());
        }
        SecurityCommand::VerifyEnclave { dir } => {
            let e = kohonav_security::verify_enclave(&dir)?;
            println!(
                "enclave {}: {} valid {} .. {}",
                e.dir.display(),
                e.subject,
                e.not_before,
                e.not_after
            );
        }
    }
    Ok(())
}
