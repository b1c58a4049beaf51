//! Where a worker runs, read from its environment: the host, the Slurm job and
//! array task it belongs to (its name, `slurm-JOB_TASK@host`), and the threads its
//! allocation grants (`SLURM_CPUS_PER_TASK`, else the machine's cores).

/// The worker's place, as it registers with the coordinator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    /// The machine's host name.
    pub host: String,
    /// For people: the host, or `slurm-JOB_TASK@host` (Slurm's own `%A_%a`) in a job array.
    pub name: String,
    /// The Slurm job: an array's job id (what `sbatch` printed), or the job's own id.
    pub slurm_job: Option<String>,
    /// Threads of the allocation (`SLURM_CPUS_PER_TASK`), if Slurm set it.
    pub allocated_cpus: Option<usize>,
}

impl Placement {
    /// Reads the process environment.
    pub fn from_env() -> Self {
        Self::read(host_name(), |key| std::env::var(key).ok())
    }

    /// Reads a placement from `var` (an environment lookup), on `host`; inside a Slurm
    /// job the node's name as Slurm knows it (`SLURMD_NODENAME`) is the host.
    pub fn read(host: String, var: impl Fn(&str) -> Option<String>) -> Self {
        let var = |key: &str| var(key).map(|value| value.trim().to_owned()).filter(|value| !value.is_empty());
        let host = var("SLURMD_NODENAME").unwrap_or(host);
        let array = var("SLURM_ARRAY_JOB_ID").zip(var("SLURM_ARRAY_TASK_ID"));
        let (slurm_job, task) = match array {
            Some((job, task)) => (Some(job), Some(task)),
            None => (var("SLURM_JOB_ID"), None),
        };
        let name = match (&slurm_job, &task) {
            (Some(job), Some(task)) => format!("slurm-{job}_{task}@{host}"),
            (Some(job), None) => format!("slurm-{job}@{host}"),
            _ => host.clone(),
        };
        let allocated_cpus = var("SLURM_CPUS_PER_TASK").and_then(|cpus| cpus.parse().ok()).filter(|&cpus| cpus > 0);
        Self { host, name, slurm_job, allocated_cpus }
    }

    /// Compute threads when none were asked for: the allocation's, else the machine's cores.
    pub fn default_threads(&self) -> usize {
        self.allocated_cpus.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    }
}

/// The kernel's host name first: `HOSTNAME` may be inherited from another machine (sbatch
/// exports the login node's environment, and bash keeps an inherited `HOSTNAME`).
fn host_name() -> String {
    let file = |path: &str| std::fs::read_to_string(path).ok().map(|name| name.trim().to_owned());
    file("/proc/sys/kernel/hostname")
        .or_else(|| file("/etc/hostname"))
        .or_else(|| std::env::var("HOSTNAME").ok())
        .filter(|name| !name.is_empty())
        .unwrap_or_else(|| "unknown".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placement(vars: &[(&str, &str)]) -> Placement {
        let vars: Vec<(String, String)> = vars.iter().map(|(k, v)| ((*k).to_owned(), (*v).to_owned())).collect();
        Placement::read("node7".into(), |key| vars.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone()))
    }

    #[test]
    fn an_array_task_is_named_by_its_array_job_and_task_as_slurm_writes_them() {
        let task = placement(&[
            ("SLURM_JOB_ID", "1236"),
            ("SLURM_ARRAY_JOB_ID", "1234"),
            ("SLURM_ARRAY_TASK_ID", "2"),
            ("SLURM_CPUS_PER_TASK", "4"),
        ]);
        assert_eq!(task.name, "slurm-1234_2@node7");
        assert_eq!(task.slurm_job.as_deref(), Some("1234"), "the id sbatch printed, not the task's own");
        assert_eq!((task.allocated_cpus, task.default_threads()), (Some(4), 4));
    }

    #[test]
    fn inside_slurm_the_node_is_the_one_slurm_names() {
        let task = placement(&[("SLURM_JOB_ID", "5"), ("SLURMD_NODENAME", "gpu12"), ("HOSTNAME", "login1")]);
        assert_eq!((task.host.as_str(), task.name.as_str()), ("gpu12", "slurm-5@gpu12"));
    }

    #[test]
    fn a_plain_job_and_no_job_are_named_too() {
        let job = placement(&[("SLURM_JOB_ID", "99")]);
        assert_eq!((job.name.as_str(), job.slurm_job.as_deref()), ("slurm-99@node7", Some("99")));
        let bare = placement(&[("SLURM_CPUS_PER_TASK", "0")]);
        assert_eq!((bare.name.as_str(), bare.slurm_job.as_deref(), bare.allocated_cpus), ("node7", None, None));
        assert!(bare.default_threads() >= 1);
    }
}
