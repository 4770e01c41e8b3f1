//! DP's grid steps of one stage and demand ([`abc_opt::DpProblem::grid_steps`]), mode by mode
//! over runs of SoC grid points.
//!
//! A mode's grid states differ only in SoC, and a torque split serves a run of them
//! ([`SplitAcrossSoc`]). Whether a mode copies an earlier gear mode's step
//! ([`hev_model::Vehicle::same_step_in_gear`]) or resteps an earlier engine mode's but for the
//! clock ([`hev_model::Vehicle::clock_restep`]) depends on the SoC only through the split the
//! earlier mode stepped it with. So each mode's grid points fall into runs: stepped by one split
//! of its own, or copied or restepped from another mode. A later mode decides once per run of
//! its candidates' runs, and copies a whole run at once; only the points it steps or resteps
//! are visited one by one. The result is the point-by-point order's, exactly: every point is
//! decided from the same candidates in the same order with the same answers.

use std::cell::RefCell;

use abc_opt::problem::INFEASIBLE_PENALTY;
use abc_opt::{DpProblem, GridStep, SharedSteps};
use hev_model::battery::SocPoint;
use hev_model::{ClockRestep, PreparedSegment, SocGates, SplitAcrossSoc, VehicleState};

use super::{EngagedKey, HevProblem, TubeKey};

/// Grid points of one mode up to `end` (from the end of the mode's run before), treated alike.
#[derive(Debug, Clone, Copy)]
struct Run {
    end: usize,
    /// The mode's own split that stepped the run (its index in [`Scratch::splits`]); None: the
    /// run copied or restepped another mode's steps, so no later mode may build on it.
    split: Option<usize>,
}

/// An earlier mode a mode may take its steps from, and the answers asked of its splits.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    mode: usize,
    /// An earlier gear mode (copy its step) or an earlier engine mode of the same gear (restep
    /// its step for the clock).
    kind: Kind,
    /// Its run that holds the current grid point (index in [`Scratch::runs`]).
    run: usize,
    /// The last split asked about and the answer.
    answer: Option<(usize, Answer)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Gear,
    Clock,
}

#[derive(Debug, Clone, Copy)]
enum Answer {
    Same(bool),
    Restep(Option<ClockRestep>),
}

/// What a run of a mode's grid points takes.
enum Treatment {
    Copy(usize),
    Restep(usize, ClockRestep),
    Step,
}

/// One thread's working memory, kept between calls (a stage's grid steps allocate nothing
/// once it is large enough).
#[derive(Default)]
struct Scratch {
    /// Where a mode's own split stepped its grid points, their next states but for the SoC
    /// (what a later engine mode's restep reads), run by run, mode after mode.
    next_runs: Vec<NextRun>,
    /// Per mode, where its next runs begin in `next_runs` (they end where the next mode's
    /// begin).
    mode_next_runs: Vec<usize>,
    /// The runs of every mode so far, mode after mode.
    runs: Vec<Run>,
    /// Per mode, where its runs begin in `runs` (they end where the next mode's begin).
    mode_runs: Vec<usize>,
    /// Every split a mode made, as it was when it served its runs.
    splits: Vec<SplitAcrossSoc>,
    candidates: Vec<Candidate>,
    /// Per mode, its grid state but for the SoC.
    templates: Vec<VehicleState>,
    /// A tube's battery points (its grid moves with the stage), and what they were made of.
    tube_cells: Vec<SocPoint>,
    tube_cells_of: Option<TubeKey>,
    /// The next SoCs of a run of grid points one split served, and where they lie on the next
    /// stage's grid.
    socs: Vec<f64>,
    positions: Vec<f64>,
    /// The battery's gate at each grid point over the stage's time, and what it was made for:
    /// every demand and mode of a stage (and every stage of the same time on the same grid)
    /// asks the same points' gates.
    gates: SocGates,
    gates_of: Option<GatesKey>,
}

/// Grid points `start..end` of a mode that its own split stepped to `next` but for the SoC.
#[derive(Debug, Clone, Copy)]
struct NextRun {
    start: usize,
    end: usize,
    next: VehicleState,
}

/// What a stage's gates are made of: the grid's identity, the tube's stage (None: the whole
/// window's points) and the segment's time, as bits.
type GatesKey = (u64, Option<usize>, u64);

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// Appends `start..end` with `split` to the runs of the mode whose runs begin at `first`,
/// merged into its last run where that one ends at `start` with the same split.
#[inline]
fn push_run(runs: &mut Vec<Run>, first: usize, start: usize, end: usize, split: Option<usize>) {
    if runs.len() > first {
        let last = runs.last_mut().expect("a run");
        if last.end == start && last.split == split {
            last.end = end;
            return;
        }
    }
    runs.push(Run { end, split });
}

impl HevProblem<'_> {
    /// [`abc_opt::DpProblem::grid_steps`] of this problem.
    pub(super) fn grid_steps_by_runs(
        &self,
        stage: usize,
        u: f64,
        out: &mut [GridStep],
        shared: &mut Vec<SharedSteps>,
    ) {
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.grid_steps_in(&mut s, stage, u, out, shared),
            // Called again from within a call on this thread: its own memory.
            Err(_) => self.grid_steps_in(&mut Scratch::default(), stage, u, out, shared),
        })
    }

    fn grid_steps_in(
        &self,
        sc: &mut Scratch,
        stage: usize,
        u: f64,
        out: &mut [GridStep],
        shared: &mut Vec<SharedSteps>,
    ) {
        let g = self.dp_grid;
        // The grid states' speed is the nominal run's; where that run was slowed (a climb at the
        // traction limit) it is not the speed the segment was prepared for: prepare for it here.
        let speed = self.grid_state_in_mode(stage, 0, 0).speed_mps;
        let own;
        let prep: &PreparedSegment = match self.prepared.get(stage) {
            Some((p, _)) if p.speed_mps().to_bits() == speed.to_bits() => p,
            _ => {
                own = self
                    .vehicle
                    .prepare_for_planning(speed, &self.segments[stage]);
                &own
            }
        };
        let engines = self.engines_at(stage);
        let slots = self.gear_modes.modes_in_use(stage) * engines;
        let Scratch {
            next_runs,
            mode_next_runs,
            runs,
            mode_runs,
            splits,
            candidates,
            templates,
            tube_cells,
            tube_cells_of,
            socs,
            positions,
            gates,
            gates_of,
        } = sc;
        let cells: &[SocPoint] = if let Some(key) = self.tube_key(stage) {
            // Every demand of the stage steps the same points: looked up at its first.
            if *tube_cells_of != Some(key) {
                let v = &self.vehicle;
                tube_cells.clear();
                tube_cells.extend((0..g).map(|j| v.soc_point(self.grid_soc(stage, j))));
                *tube_cells_of = Some(key);
            }
            tube_cells
        } else {
            &self.dp_cells
        };
        let time_s = prep.aimed_time_s();
        let gates_key = (
            self.dp_grid_id,
            self.tube_key(stage).map(|(_, stage)| stage),
            time_s.to_bits(),
        );
        if *gates_of != Some(gates_key) {
            self.vehicle.fill_soc_gates(gates, cells, time_s);
            *gates_of = Some(gates_key);
        }
        let gates: &SocGates = gates;
        // Every step ends on the next stage's grid, the same for all.
        let into = self.grid_at(stage + 1);
        // A step of `cost` (the objective's) to `soc` in `mode`; leaving a tube is infeasible.
        let step_at = move |cost: f64, soc: f64, position: f64, mode: usize| {
            let outside = if into.holds(soc) {
                0.0
            } else {
                INFEASIBLE_PENALTY
            };
            GridStep {
                cost: cost + outside,
                position,
                mode,
            }
        };
        let step_into =
            move |cost: f64, soc: f64, mode: usize| step_at(cost, soc, into.position(soc), mode);
        templates.clear();
        templates.extend((0..slots).map(|mode| self.grid_state_in_mode(stage, 0, mode)));
        if socs.len() < g {
            socs.resize(g, 0.0);
            positions.resize(g, 0.0);
        }
        runs.clear();
        mode_runs.clear();
        next_runs.clear();
        mode_next_runs.clear();
        splits.clear();
        shared.clear();
        for mode in 0..slots {
            let (first, engine) = (mode - mode % engines, mode % engines);
            let template = templates[mode];
            // The same engine mode in earlier gear modes, then the earlier engine modes of this
            // gear: the order the point-by-point decision asks them in.
            candidates.clear();
            let candidate = |mode: usize, kind: Kind| Candidate {
                mode,
                kind,
                run: mode_runs[mode],
                answer: None,
            };
            candidates.extend(
                (engine..first)
                    .step_by(engines)
                    .map(|b| candidate(b, Kind::Gear)),
            );
            candidates.extend((first..mode).map(|b| candidate(b, Kind::Clock)));
            let runs_from = runs.len();
            mode_next_runs.push(next_runs.len());
            let mut split = SplitAcrossSoc::new(u);
            splits.push(split);
            let mut split_ix = splits.len() - 1;
            let mut next_mode_seen: Option<(EngagedKey, usize)> = None;
            let mut next_mode = |next: &VehicleState| {
                let key = (next.gear, next.engine_on, next.engine_state_s.to_bits());
                match next_mode_seen {
                    Some((k, m)) if k == key => m,
                    _ => {
                        let m = self.mode_of(stage + 1, next);
                        next_mode_seen = Some((key, m));
                        m
                    }
                }
            };
            let mut j = 0;
            while j < g {
                // The points up to `end` lie in one run of every candidate: decided alike.
                let mut end = g;
                for c in candidates.iter_mut() {
                    while runs[c.run].end <= j {
                        c.run += 1;
                    }
                    end = end.min(runs[c.run].end);
                }
                let soc = cells[j].cell.soc;
                let at = |m: usize| VehicleState {
                    soc,
                    ..templates[m]
                };
                let mut treatment = Treatment::Step;
                for c in candidates.iter_mut() {
                    let Some(s) = runs[c.run].split else {
                        continue;
                    };
                    let answer = match c.answer {
                        Some((k, a)) if k == s => a,
                        _ => {
                            let (bs, st) = (at(c.mode), at(mode));
                            let a = match c.kind {
                                Kind::Gear => Answer::Same(
                                    self.vehicle.same_step_in_gear(prep, &splits[s], &bs, &st),
                                ),
                                Kind::Clock => Answer::Restep(
                                    self.vehicle.clock_restep(prep, &splits[s], &bs, &st),
                                ),
                            };
                            c.answer = Some((s, a));
                            a
                        }
                    };
                    match answer {
                        Answer::Same(true) => treatment = Treatment::Copy(c.mode),
                        Answer::Restep(Some(r)) => treatment = Treatment::Restep(c.mode, r),
                        _ => continue,
                    }
                    break;
                }
                match treatment {
                    Treatment::Copy(b) => {
                        // Named as shared, the points are valued as mode b's and their steps
                        // are not read: not copied. (No later mode builds on a copied run.)
                        match shared.last_mut() {
                            Some(r) if r.mode == mode && r.from == b && r.end == j => r.end = end,
                            _ => shared.push(SharedSteps {
                                mode,
                                from: b,
                                start: j,
                                end,
                            }),
                        }
                        push_run(runs, runs_from, j, end, None);
                    }
                    Treatment::Restep(b, r) => {
                        // The same SoC, so the same cost and position; the next state's mode
                        // to look up, once per run of the base's next states. The points lie in
                        // a run the base stepped with its own split: its next runs cover them.
                        let base_runs = &next_runs[mode_next_runs[b]..mode_next_runs[b + 1]];
                        let first = base_runs.partition_point(|n| n.end <= j);
                        let mut jj = j;
                        for n in &base_runs[first..] {
                            if jj >= end {
                                break;
                            }
                            debug_assert!(n.start <= jj, "a restep base's point without a next");
                            let to_mode = next_mode(&r.next(&n.next));
                            let upto = n.end.min(end);
                            for k in jj..upto {
                                out[mode * g + k] = GridStep {
                                    mode: to_mode,
                                    ..out[b * g + k]
                                };
                            }
                            jj = upto;
                        }
                        debug_assert_eq!(jj, end, "a restep base's points without a next");
                        push_run(runs, runs_from, j, end, None);
                    }
                    Treatment::Step => {
                        // Only an earlier engine mode of a gear is a later one's restep base.
                        let keep_nexts = engine + 1 < engines;
                        // An earlier gear mode's split that stepped these points: a split made
                        // here takes its gears' evaluations (only the gear chosen is
                        // evaluated again).
                        let beside =
                            candidates
                                .iter()
                                .filter(|c| c.kind == Kind::Gear)
                                .find_map(|c| {
                                    runs[c.run].split.map(|s| (splits[s], templates[c.mode]))
                                });
                        let mut over = self.vehicle.split_over(prep, &mut split, &template);
                        let mut run_start = j;
                        let mut jj = j;
                        while jj < end {
                            // The points the split serves, their battery part in one loop.
                            if let Some(run) =
                                over.step_served_gated(gates, jj, &mut socs[..end - jj])
                            {
                                let cost = self.cost_of(run.fuel_g);
                                let to_mode = next_mode(&run.next);
                                let (at, served) = (mode * g + jj, &socs[..run.count]);
                                let at_grid = &mut positions[..run.count];
                                into.positions(served, at_grid);
                                for ((o, &soc), &position) in
                                    out[at..].iter_mut().zip(served).zip(at_grid.iter())
                                {
                                    *o = step_at(cost, soc, position, to_mode);
                                }
                                if keep_nexts {
                                    next_runs.push(NextRun {
                                        start: jj,
                                        end: jj + run.count,
                                        next: run.next,
                                    });
                                }
                                jj += run.count;
                                continue;
                            }
                            let (next, fuel_g) = match &beside {
                                Some((base, base_state)) => {
                                    over.step_beside(&cells[jj], base, base_state)
                                }
                                None => over.step(&cells[jj]),
                            };
                            let sp = over.split();
                            if sp.splits_made() != splits[split_ix].splits_made() {
                                if run_start < jj {
                                    push_run(runs, runs_from, run_start, jj, Some(split_ix));
                                    run_start = jj;
                                }
                                splits.push(*sp);
                                split_ix = splits.len() - 1;
                            }
                            if keep_nexts {
                                next_runs.push(NextRun {
                                    start: jj,
                                    end: jj + 1,
                                    next,
                                });
                            }
                            let cost = self.cost_of(fuel_g);
                            out[mode * g + jj] = step_into(cost, next.soc, next_mode(&next));
                            jj += 1;
                        }
                        push_run(runs, runs_from, run_start, end, Some(split_ix));
                    }
                }
                j = end;
            }
            mode_runs.push(runs_from);
        }
        mode_next_runs.push(next_runs.len());
    }
}
