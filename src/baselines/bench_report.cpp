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

std::vector<std::string> scenes_of(const std::vector<BenchRow>& rows) {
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
const BenchRow* find(const std::vector<BenchRow>& rows, const std::string& scene,
                     const std::string& method, int k) {
  for (const auto& r : rows) {
    if (r.scene == scene && r.method == method && r.drones == k) return &r;
  }
  return nullptr;
}

std::string csv_text(const std::vector<BenchRow>& rows) {
  std::ostringstream o;
  o << "scene,method,drones,mission_time_s,recon_time_s,longest_drone_s,coverage,coverage_recon,"
       "fine_coverage_0p1,rmse_m,collisions,safety_violations,min_clearance_m,prior_violations,"
       "drones_used,time_to_80pct_s,time_to_90pct_s,time_to_95pct_s,voxel_m,safety_radius_m,"
       "samples,plan_compute_s,wall_s,coverage_box_exit\n";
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
      << fmt("%.5f", r.coverage_box_exit) << '\n';
  }
  return o.str();
}

std::string curve_text(const std::vector<BenchRow>& rows) {
  std::ostringstream o;
  o << "scene,method,drones,t_s,coverage\n";
  for (const auto& r : rows) {
    const int n = 200;
    for (int i = 0; i <= n; ++i) {
      const double t = r.mission_time_s * i / n;
      o << r.scene << ',' << r.method << ',' << r.drones << ',' << fmt("%.2f", t) << ','
        << fmt("%.5f", r.coverage_at(t)) << '\n';
    }
  }
  return o.str();
}

std::string results_md(const std::vector<BenchRow>& rows, const std::string& command) {
  const auto scenes = scenes_of(rows);
  const auto ks = drones_of(rows);
  const auto methods = methods_of(rows);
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
    o << "| " << r.scene << " | " << r.drones << " | " << r.method << " | " << r.drones_used
      << " | " << r.prior_violations << " | " << details << " |\n";
  }

  bool any_warning = false;
  for (const auto& r : rows) any_warning = any_warning || !r.warnings.empty();
  if (any_warning) {
    o << "\n## Warnings\n\n";
    for (const auto& r : rows) {
      for (const auto& w : r.warnings) {
        o << "- " << r.scene << ", " << r.method << ", K = " << r.drones << ": " << w << '\n';
      }
    }
  }
  o << "\nPlots: `coverage_<scene>_k<K>.png`; curves in `coverage_over_time.csv`.\n";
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
  for (const auto& r : rows) {
    o << "| " << r.scene << " | " << r.drones << " | " << r.method << " |";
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
  for (const auto& s : scenes_of(rows)) {
    for (int k : drones_of(rows)) {
      eval::LinePlot plot;
      plot.title = s + ": coverage over mission time, " + std::to_string(k) + " drone(s)";
      plot.x_label = "mission time, s";
      plot.y_label = "coverage";
      for (const auto& r : rows) {
        if (r.scene != s || r.drones != k) continue;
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
        plot.save(dir / ("coverage_" + s + "_k" + std::to_string(k) + ".png"));
      }
    }
  }
}

}  // namespace sweepmap::baselines
