//! `mahdrl plot`: figures from the files of `train`, `simulate` and `eval`.

use crate::plot::{self, Figure, Format};
use anyhow::{bail, Result};
use std::path::PathBuf;

/// Where and how the figure is written.
#[derive(Debug, clap::Args)]
pub struct FigureArgs {
    /// Image file to write (replaced atomically if it exists).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Image format.
    #[arg(long, value_enum, default_value = "png")]
    pub format: Format,
    /// Width and height in pixels.
    #[arg(long, value_name = "WxH", default_value = "1200x800", value_parser = plot::parse_size)]
    pub size: (u32, u32),
}

impl FigureArgs {
    fn figure(&self) -> Figure {
        Figure {
            out: self.out.clone(),
            format: self.format,
            size: self.size,
        }
    }
}

#[derive(Debug, clap::Subcommand)]
pub enum PlotCommand {
    /// Learning curves from train.csv (Fig. 4): per scheme the rolling mean over episodes,
    /// averaged across seeds, with a 95 % band across seeds.
    Curves {
        /// Run folders, folders above runs (every folder below with a train.csv is a run) or
        /// train.csv files.
        #[arg(long, value_name = "RUN_OR_DIR", required = true, num_args = 1..)]
        input: Vec<PathBuf>,
        /// The column to draw.
        #[arg(long, default_value = "c_total")]
        column: String,
        /// Rows (episodes, or validations) of the rolling mean.
        #[arg(long, default_value_t = 20)]
        window: usize,
        /// The file of each run: train.csv (training episodes) or validate.csv (the test
        /// stage on the validation episodes, train.validate_every).
        #[arg(long, value_enum, default_value = "train")]
        source: plot::CurveSource,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// C_total accumulated over the slots of slots.csv (Fig. 5), mean over episodes with a
    /// 95 % band.
    Slots {
        /// Eval or simulate folders, or their slots.csv; the episodes of several are pooled
        /// per scheme (e.g. one eval folder per training seed).
        #[arg(long, value_name = "EVAL_DIR", required = true, num_args = 1..)]
        input: Vec<PathBuf>,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// Bars of c_total_mean per scheme from eval.csv files with 95 % interval whiskers.
    Bars {
        /// eval.csv files (or folders holding one), e.g. one per training seed.
        #[arg(long, value_name = "EVAL_CSV", required = true, num_args = 1..)]
        input: Vec<PathBuf>,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// A metric of `sweep merge`'s stats.csv against a swept key (Figs. 6, 9, 10): one line
    /// per scheme (and per value of --series) with 95 % Student-t whiskers across seeds.
    Sweep {
        /// The stats.csv of `mahdrl sweep merge`.
        #[arg(long, value_name = "STATS_CSV")]
        summary: PathBuf,
        /// The swept key on the x axis, e.g. scenario.uavs.
        #[arg(long, value_name = "KEY")]
        x: String,
        /// A swept key with one line per value, e.g. wn.c_min.
        #[arg(long, value_name = "KEY")]
        series: Option<String>,
        /// The metric to draw: c_total_mean, wn_cmin_met_mean, uav_battery_ok_rate,
        /// safety_violations_mean, train_s (Fig. 6) or eval_s.
        #[arg(long, default_value = "c_total_mean")]
        metric: String,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// UAV paths with their WET slots and the WN positions of one episode (Fig. 8).
    Trajectories {
        /// A simulate or eval folder (uav_trace.csv, wn_trace.csv, config.toml).
        #[arg(long, value_name = "DIR")]
        input: PathBuf,
        /// Episode to draw.
        #[arg(long, default_value_t = 1)]
        episode: usize,
        /// Scheme to draw (default: the first one in the file).
        #[arg(long)]
        scheme: Option<String>,
        #[command(flatten)]
        figure: FigureArgs,
    },
    /// WN types and batteries over one episode, two panels (Fig. 7).
    Nodes {
        /// A simulate or eval folder (wn_trace.csv).
        #[arg(long, value_name = "DIR")]
        input: PathBuf,
        /// Episode to draw.
        #[arg(long, default_value_t = 1)]
        episode: usize,
        /// Scheme to draw (default: the first one in the file).
        #[arg(long)]
        scheme: Option<String>,
        #[command(flatten)]
        figure: FigureArgs,
    },
}

fn check_episode(episode: usize) -> Result<()> {
    if episode == 0 {
        bail!("--episode must be at least 1 (episodes are numbered from 1)");
    }
    Ok(())
}

pub fn run(cmd: PlotCommand) -> Result<()> {
    let out = match cmd {
        PlotCommand::Curves {
            input,
            column,
            window,
            source,
            figure,
        } => {
            let curves = plot::read_curves(&input, &column, window, source)?;
            plot::draw_curves(&curves, &figure.figure())?;
            figure.out
        }
        PlotCommand::Slots { input, figure } => {
            plot::draw_slots(&plot::read_slots(&input)?, &figure.figure())?;
            figure.out
        }
        PlotCommand::Sweep {
            summary,
            x,
            series,
            metric,
            figure,
        } => {
            let lines = plot::read_sweep(&summary, &x, series.as_deref(), &metric)?;
            plot::draw_sweep(&lines, &figure.figure())?;
            figure.out
        }
        PlotCommand::Bars { input, figure } => {
            plot::draw_bars(&plot::read_bars(&input)?, &figure.figure())?;
            figure.out
        }
        PlotCommand::Trajectories {
            input,
            episode,
            scheme,
            figure,
        } => {
            check_episode(episode)?;
            let t = plot::read_trajectories(&input, scheme.as_deref(), episode)?;
            plot::draw_trajectories(&t, &figure.figure())?;
            figure.out
        }
        PlotCommand::Nodes {
            input,
            episode,
            scheme,
            figure,
        } => {
            check_episode(episode)?;
            let n = plot::read_nodes(&input, scheme.as_deref(), episode)?;
            plot::draw_nodes(&n, &figure.figure())?;
            figure.out
        }
    };
    eprintln!("wrote {}", out.display());
    Ok(())
}
