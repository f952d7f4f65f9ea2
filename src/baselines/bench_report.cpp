// The files of `sweepmap bench`: results.csv, coverage_over_time.csv, results.md (Tables I and
// III of the thesis, time to reach a coverage), compute.md (Table II) and coverage plots.
#include <sweepmap/baselines/bench.hpp>
#include <sweepmap/eval/line_plot.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

namespace sweepmap::baselines {
namespace {

std::string fmt(const char* f, double v) {
  if (!std::isfinite(v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
std::string pct(double v) {
  return std::isfinite(v) ? fmt("%.1f %%", 100.0 * v) : "—";
}
std::string secs(double v) {
  return std::isfinite(v) ? fmt("%.1f s", v) : "—";
}

io::Rgb method_color(const std::string& m) {
  if (m == "ours") return {0, 90, 200};
  if (m == "recon") return {120, 120, 120};
  if (m == "oblique") return {220, 120, 0};
  if (m == "orbit") return {40, 160, 60};
  if (m == "nbv") return {200, 30, 40};
  return {0, 0, 0};
}

bool several_seeds(const std::vector<BenchRow>& rows) {
  for (const auto& r : rows) {
    if (r.seed != rows.front().seed) return true;
  }
  return false;
}
/// What the per-run tables call a run: the scene, and its seed when the rows hold several.
std::string run_label(const BenchRow& r, bool seeds) {
  return seeds ? r.scene + " (seed " + std::to_string(r.seed) + ")" : r.scene;
}
/// The runs' labels in first-seen order.
std::vector<std::string> scenes_of(const std::vector<BenchRow>& rows) {
  const bool seeds = several_seeds(rows);
  std::vector<std::string> s;
  for (const auto& r : rows) {
    const std::string l = run_label(r, seeds);
    if (std::find(s.begin(), s.end(), l) == s.end()) s.push_back(l);
  }
  return s;
}
std::vector<std::string> base_scenes_of(const std::vector<BenchRow>& rows) {
  std::vector<std::string> s;
  for (const auto& r : rows) {
    if (std::find(s.begin(), s.end(), r.scene) == s.end()) s.push_back(r.scene);
  }
  return s;
}
std::vector<int> drones_of(const std::vector<BenchRow>& rows) {
  std::set<int> k;
  for (const auto& r : rows) k.insert(r.drones);
  return {k.begin(), k.end()};
}
std::vector<std::string> methods_of(const std::vector<BenchRow>& rows) {
  std::vector<std::string> m;
  for (const auto& r : rows) {
    if (std::find(m.begin(), m.end(), r.method) == m.end()) m.push_back(r.method);
  }
  return m;
}
/// The row of a run (`label`: run_label) × method × drone count.
const BenchRow* find(const std::vector<BenchRow>& rows, const std::string& label,
                     const std::string& method, int k) {
  const bool seeds = several_seeds(rows);
  for (const auto& r : rows) {
    if (run_label(r, seeds) == label && r.method == method && r.drones == k) return &r;
  }
  return nullptr;
}

/// Mean and range of values, as "mean (min–max)" with `f` for each.
std::string spread(const std::vector<double>& v, const char* f, double scale = 1.0,
                   const char* unit = "") {
  if (v.empty()) return "—";
  double sum = 0.0, lo = v.front(), hi = v.front();
  for (double x : v) {
    sum += x;
    lo = std::min(lo, x);
    hi = std::max(hi, x);
  }
  return fmt(f, scale * sum / v.size()) + unit + " (" + fmt(f, scale * lo) + "–" +
         fmt(f, scale * hi) + unit + ")";
}

/// Over the seeds: per scene, drone count and method, the mean and range of mission time and
/// coverage; and ours's time to each baseline's coverage over that baseline's time, per seed.
std::string seeds_md(const std::vector<BenchRow>& rows) {
  std::set<std::uint64_t> seed_set;
  for (const auto& r : rows) seed_set.insert(r.seed);
  const std::vector<std::uint64_t> seeds(seed_set.begin(), seed_set.end());
  std::string list;
  for (const auto sd : seeds) list += (list.empty() ? "" : ", ") + std::to_string(sd);
  std::ostringstream o;
  o << "\n## Over the seeds (" << list
    << "): mean (min–max)\n\nEach seed is a run of its own: the recon's depth noise, and so "
       "the prior and every plan on it, differ; the methods of one seed share its recon.\n\n"
       "| scene | K | method | runs | mission time | coverage | collisions (total) |\n"
       "|---|---|---|---|---|---|---|\n";
  const auto ks = drones_of(rows);
  const auto methods = methods_of(rows);
  for (const auto& s : base_scenes_of(rows)) {
    for (int k : ks) {
      for (const auto& m : methods) {
        std::vector<double> t, c;
        int collisions = 0;
        for (const auto& r : rows) {
          if (r.scene != s || r.drones != k || r.method != m) continue;
          t.push_back(r.mission_time_s);
          c.push_back(r.coverage);
          collisions += r.collisions;
        }
        if (t.empty()) continue;
        o << "| " << s << " | " << k << " | " << m << " | " << t.size() << " | "
          << spread(t, "%.1f", 1.0, " s") << " | " << spread(c, "%.1f", 100.0, " %") << " | "
          << collisions << " |\n";
      }
    }
  }
  o << "\nOurs at the baseline's coverage over the seeds: per seed, t(ours → c) ÷ the baseline's "
       "mission time (as above); never: the seeds where ours does not reach c.\n\n"
       "| scene | K | baseline | ratio | never |\n|---|---|---|---|---|\n";
  for (const auto& s : base_scenes_of(rows)) {
    for (int k : ks) {
      for (const auto& m : methods) {
        if (m == "ours") continue;
        std::vector<double> ratio;
        int never = 0, runs = 0;
        for (const auto sd : seeds) {
          const BenchRow *ours = nullptr, *b = nullptr;
          for (const auto& r : rows) {
            if (r.scene != s || r.drones != k || r.seed != sd) continue;
            if (r.method == "ours") ours = &r;
            if (r.method == m) b = &r;
          }
          if (!ours || !b || !(b->mission_time_s > 0.0)) continue;
          ++runs;
          const double t = ours->time_to(b->coverage);
          if (std::isfinite(t)) {
            ratio.push_back(t / b->mission_time_s);
          } else {
            ++never;
          }
        }
        if (runs == 0) continue;
        o << "| " << s << " | " << k << " | " << m << " | " << spread(ratio, "%.2f") << " | "
          << never << " of " << runs << " |\n";
      }
    }
  }
  return o.str();
}

std::string csv_text(const std::vector<BenchRow>& rows) {
  std::ostringstream o;
  o << "scene,method,drones,mission_time_s,recon_time_s,longest_drone_s,coverage,coverage_recon,"
       "fine_coverage_0p1,rmse_m,collisions,safety_violations,min_clearance_m,prior_violations,"
       "drones_used,time_to_80pct_s,time_to_90pct_s,time_to_95pct_s,voxel_m,safety_radius_m,"
       "samples,plan_compute_s,wall_s,coverage_box_exit,seed\n";
  for (const auto& r : rows) {
    double plan_s = 0.0;
    for (const auto& [stage, s] : r.stage_seconds) {
      if (stage != "map" && stage != "evaluate") plan_s += s;
    }
    o << r.scene << ',' << r.method << ',' << r.drones << ',' << fmt("%.3f", r.mission_time_s)
      << ',' << fmt("%.3f", r.recon_time_s) << ',' << fmt("%.3f", r.longest_drone_s) << ','
      << fmt("%.5f", r.coverage) << ',' << fmt("%.5f", r.coverage_recon) << ','
      << (r.fine ? fmt("%.5f", r.fine_coverage) : "") << ','
      << (r.fine ? fmt("%.4f", r.fine_rmse_m) : "") << ',' << r.collisions << ','
      << r.safety_violations << ',' << fmt("%.3f", r.min_clearance_m) << ',' << r.prior_violations
      << ',' << r.drones_used << ',' << fmt("%.2f", r.time_to(0.8)) << ','
      << fmt("%.2f", r.time_to(0.9)) << ',' << fmt("%.2f", r.time_to(0.95)) << ','
      << fmt("%.3f", r.voxel_m) << ',' << fmt("%.3f", r.safety_radius_m) << ',' << r.samples << ','
      << fmt("%.3f", plan_s) << ',' << fmt("%.3f", r.wall_s) << ','
      << fmt("%.5f", r.coverage_box_exit) << ',' << r.seed << '\n';
  }
  return o.str();
}

std::string curve_text(const std::vector<BenchRow>& rows) {
  std::ostringstream o;
  o << "scene,method,drones,t_s,coverage,seed\n";
  for (const auto& r : rows) {
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      const double t = r.mission_time_s * i / n;
      o << r.scene << ',' << r.method << ',' << r.drones << ',' << fmt("%.2f", t) << ','
        << fmt("%.5f", r.coverage_at(t)) << ',' << r.seed << '\n';
    }
  }
  return o.str();
}

std::string results_md(const std::vector<BenchRow>& rows, const std::string& command) {
  const auto scenes = scenes_of(rows);
  const auto ks = drones_of(rows);
  const auto methods = methods_of(rows);
  const bool seeds = several_seeds(rows);
  std::ostringstream o;
  o << "# sweepmap bench: results\n\n";
  if (!command.empty()) o << "Command: `" << command << "`  \n";
  o << "Machine: " << machine_description() << "\n\n";
  o << "Every method flies after the same recon (same prior map), with the same camera, trigger "
       "rate, drones and safety radius, and is scored by the same rules (DESIGN §4). Mission "
       "time = recon + the longest drone.\n\n";

  o << "## Mission time (thesis Table I): mission time (recon time)\n\n| scene | method |";
  for (int k : ks) o << " K = " << k << " |";
  o << "\n|---|---|";
  for (std::size_t i = 0; i < ks.size(); ++i) o << "---|";
  o << '\n';
  for (const auto& s : scenes) {
    for (const auto& m : methods) {
      o << "| " << s << " | " << m << " |";
      for (int k : ks) {
        const BenchRow* r = find(rows, s, m, k);
        o << ' '
          << (r ? secs(r->mission_time_s) + " (" + secs(r->recon_time_s) + ")" : std::string("—"))
          << " |";
      }
      o << '\n';
    }
  }

  o << "\n## Coverage and reconstruction (thesis Table III)\n\n"
       "coverage: observable ground-truth samples seen well (DESIGN §4); fine: fine-TSDF (0.1 m) "
       "surface recall at 0.1 m; RMSE of the fine surface to the truth.\n\n| scene | method |";
  for (int k : ks) o << " K=" << k << " coverage | K=" << k << " fine 0.1 m | K=" << k << " RMSE |";
  o << "\n|---|---|";
  for (std::size_t i = 0; i < ks.size(); ++i) o << "---|---|---|";
  o << '\n';
  for (const auto& s : scenes) {
    for (const auto& m : methods) {
      o << "| " << s << " | " << m << " |";
      for (int k : ks) {
        const BenchRow* r = find(rows, s, m, k);
        if (!r) {
          o << " — | — | — |";
          continue;
        }
        o << ' ' << pct(r->coverage) << " | " << (r->fine ? pct(r->fine_coverage) : "—") << " | "
          << (r->fine ? fmt("%.3f m", r->fine_rmse_m) : "—") << " |";
      }
      o << '\n';
    }
  }

  o << "\n## Time to reach a coverage (mission time, recon included)\n\n"
       "| scene | K | method | coverage | 50 % | 80 % | 90 % | 95 % | collisions | min clearance "
       "|\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& s : scenes) {
    for (int k : ks) {
      for (const auto& m : methods) {
        const BenchRow* r = find(rows, s, m, k);
        if (!r) continue;
        o << "| " << s << " | " << k << " | " << m << " | " << pct(r->coverage) << " | "
          << secs(r->time_to(0.5)) << " | " << secs(r->time_to(0.8)) << " | "
          << secs(r->time_to(0.9)) << " | " << secs(r->time_to(0.95)) << " | " << r->collisions
          << " | "
          << (std::isfinite(r->min_clearance_m) ? fmt("%.2f m", r->min_clearance_m)
                                                : std::string("— (no flight)"))
          << " |\n";
      }
    }
  }

  // The acceptance: ours reaches oblique's coverage in ≤ 60 % of its mission time, and
  // beats nbv's mission time at equal coverage.
  o << "\n## Ours against the baselines at equal coverage\n\n"
       "t(ours → c): mission time at which ours first reaches the baseline's final coverage c "
       "(— when it never does); ratio = t(ours → c) ÷ the baseline's mission time.\n\n"
       "| scene | K | baseline | baseline coverage c | baseline mission time | t(ours → c) | "
       "ratio |\n|---|---|---|---|---|---|---|\n";
  for (const auto& s : scenes) {
    for (int k : ks) {
      const BenchRow* ours = find(rows, s, "ours", k);
      if (!ours) continue;
      for (const auto& m : methods) {
        const BenchRow* b = find(rows, s, m, k);
        if (!b || m == "ours") continue;
        const double t = ours->time_to(b->coverage);
        o << "| " << s << " | " << k << " | " << m << " | " << pct(b->coverage) << " | "
          << secs(b->mission_time_s) << " | " << secs(t) << " | "
          << (std::isfinite(t) && b->mission_time_s > 0 ? fmt("%.2f", t / b->mission_time_s)
                                                        : std::string("—"))
          << " |\n";
      }
    }
  }

  o << "\n## Plans\n\n| scene | K | method | drones used | prior violations | details |\n"
       "|---|---|---|---|---|---|\n";
  for (const auto& r : rows) {
    std::string details;
    for (const auto& [key, v] : r.counts) {
      if (key == "drones_used") continue;
      details += (details.empty() ? "" : ", ") + key + " " + fmt("%.4g", v);
    }
    o << "| " << run_label(r, seeds) << " | " << r.drones << " | " << r.method << " | "
      << r.drones_used << " | " << r.prior_violations << " | " << details << " |\n";
  }

  bool any_warning = false;
  for (const auto& r : rows) any_warning = any_warning || !r.warnings.empty();
  if (any_warning) {
    o << "\n## Warnings\n\n";
    for (const auto& r : rows) {
      for (const auto& w : r.warnings) {
        o << "- " << run_label(r, seeds) << ", " << r.method << ", K = " << r.drones << ": " << w
          << '\n';
      }
    }
  }
  if (seeds) o << seeds_md(rows);
  o << "\nPlots: `coverage_<scene>" << (seeds ? "_s<seed>" : "")
    << "_k<K>.png`; curves in `coverage_over_time.csv`.\n";
  return o.str();
}

std::string compute_md(const std::vector<BenchRow>& rows, const std::string& command) {
  std::set<std::string> stages;
  for (const auto& r : rows) {
    for (const auto& [s, v] : r.stage_seconds) stages.insert(s);
  }
  const std::vector<std::string> order{"map", "analysis",   "clustering", "sweeps",
                                       "vrp", "trajectory", "plan",       "evaluate"};
  std::vector<std::string> cols;
  for (const auto& s : order) {
    if (stages.count(s)) cols.push_back(s);
  }
  for (const auto& s : stages) {
    if (std::find(cols.begin(), cols.end(), s) == cols.end()) cols.push_back(s);
  }
  std::ostringstream o;
  o << "# sweepmap bench: compute time per stage (thesis Table II)\n\n";
  if (!command.empty()) o << "Command: `" << command << "`  \n";
  o << "Machine: " << machine_description() << "\n\n"
    << "Wall seconds. `map` is the recon flight's simulation and the prior map (ours builds its "
       "own and may update it between rounds; the baselines of a scene and drone count share "
       "one, identical to ours's first); `analysis` of the prior is shared by orbit and nbv; "
       "`plan` is a baseline's whole planning after that; `evaluate` is execution and scoring. "
       "`wall` is the row's own time (for a baseline without the shared map and "
       "analysis).\n\n| scene | K | method |";
  for (const auto& c : cols) o << ' ' << c << " |";
  o << " wall |\n|---|---|---|";
  for (std::size_t i = 0; i <= cols.size(); ++i) o << "---|";
  o << '\n';
  const bool seeds = several_seeds(rows);
  for (const auto& r : rows) {
    o << "| " << run_label(r, seeds) << " | " << r.drones << " | " << r.method << " |";
    for (const auto& c : cols) {
      const auto it = r.stage_seconds.find(c);
      o << ' ' << (it == r.stage_seconds.end() ? std::string("—") : fmt("%.2f", it->second))
        << " |";
    }
    o << ' ' << fmt("%.1f", r.wall_s) << " |\n";
  }
  return o.str();
}

}  // namespace

std::string machine_description() {
  std::string model;
  std::ifstream cpu("/proc/cpuinfo");
  for (std::string line; std::getline(cpu, line);) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) model = line.substr(colon + 2);
      break;
    }
  }
  if (model.empty()) model = "unknown CPU";
  return model + ", " + std::to_string(std::thread::hardware_concurrency()) + " hardware threads";
}

void write_bench_outputs(const std::vector<BenchRow>& rows, const std::filesystem::path& dir,
                         const std::string& command) {
  io::ensure_output_dir(dir);
  io::write_text_file(dir / "results.csv", csv_text(rows));
  io::write_text_file(dir / "coverage_over_time.csv", curve_text(rows));
  io::write_text_file(dir / "results.md", results_md(rows, command));
  io::write_text_file(dir / "compute.md", compute_md(rows, command));
  const bool seeds = several_seeds(rows);
  std::set<std::pair<std::string, std::uint64_t>> runs;
  std::vector<std::pair<std::string, std::uint64_t>> run_order;
  for (const auto& r : rows) {
    if (runs.insert({r.scene, r.seed}).second) run_order.push_back({r.scene, r.seed});
  }
  for (const auto& [s, seed] : run_order) {
    const std::string name = seeds ? s + "_s" + std::to_string(seed) : s;
    for (int k : drones_of(rows)) {
      eval::LinePlot plot;
      plot.title = (seeds ? s + " (seed " + std::to_string(seed) + ")" : s) +
                   ": coverage over mission time, " + std::to_string(k) + " drone(s)";
      plot.x_label = "mission time, s";
      plot.y_label = "coverage";
      for (const auto& r : rows) {
        if (r.scene != s || r.seed != seed || r.drones != k) continue;
        eval::Series series;
        series.name = r.method;
        series.color = method_color(r.method);
        const int n = 200;
        for (int i = 0; i <= n; ++i) {
          const double t = r.mission_time_s * i / n;
          series.x.push_back(t);
          series.y.push_back(r.coverage_at(t));
        }
        plot.series.push_back(std::move(series));
      }
      if (!plot.series.empty()) {
        plot.save(dir / ("coverage_" + name + "_k" + std::to_string(k) + ".png"));
        // The plot of the same scene written while only its first seed had run.
        if (seeds)
          std::filesystem::remove(dir / ("coverage_" + s + "_k" + std::to_string(k) + ".png"));
      }
    }
  }
}

}  // namespace sweepmap::baselines
