// sweepmap vrp FILE.tsp --m K: min-max routing of a TSPLIB instance (mTSPLib convention).
// sweepmap vrp-bench DIR --m 2,3,5,7: every instance of DIR/best_known.csv, compared.
#include "command.hpp"

#include <sweepmap/core/error.hpp>
#include <sweepmap/vrp/solver.hpp>
#include <sweepmap/vrp/tsplib.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace sweepmap::cli {
namespace {

struct SolveArgs {
  double time_limit_s = 10.0;
  std::int64_t iterations = -1;
  std::uint64_t seed = 1;
  int threads = 1;
  int neighbours = 16;
  std::string strategy = "minmax";
};

void add_solve_args(CLI::App& cmd, SolveArgs& a) {
  cmd.add_option("--time-limit", a.time_limit_s, "seconds per solve (0 = use --iterations)")
      ->capture_default_str();
  cmd.add_option("--iterations", a.iterations, "search iterations per thread (-1 = no limit)")
      ->capture_default_str();
  cmd.add_option("--seed", a.seed, "random seed")->capture_default_str();
  cmd.add_option("--threads", a.threads, "search threads")->capture_default_str();
  cmd.add_option("--neighbours", a.neighbours, "neighbour list length of the local search")
      ->capture_default_str();
}

vrp::Strategy parse_strategy(const std::string& s) {
  if (s == "minmax") return vrp::Strategy::MinMax;
  if (s == "bisection") return vrp::Strategy::CapBisection;
  if (s == "exact") return vrp::Strategy::Exact;
  throw InputError("--strategy '" + s + "': use minmax, bisection or exact");
}

vrp::SolverOptions options(const SolveArgs& a, vrp::Strategy strategy) {
  if (a.threads < 1) throw InputError("--threads must be at least 1");
  if (a.time_limit_s <= 0 && a.iterations < 0)
    throw InputError("--time-limit 0 needs --iterations N, else the search never stops");
  vrp::SolverOptions o;
  o.strategy = strategy;
  o.time_limit_s = a.time_limit_s;
  o.max_iterations = a.iterations;
  o.seed = a.seed;
  o.threads = a.threads;
  if (a.neighbours < 1) throw InputError("--neighbours must be at least 1");
  o.neighbours = a.neighbours;
  return o;
}

// ---------------------------------------------------------------------------------------------
struct VrpArgs {
  std::string file;
  int m = 2;
  bool json = false;
  SolveArgs solve;
};

int run_vrp(const VrpArgs& args) {
  if (args.m < 1) throw InputError("--m must be at least 1 (got " + std::to_string(args.m) + ")");
  const auto inst = vrp::read_tsplib(args.file);
  const auto problem = vrp::tsplib_problem(inst, args.m);
  const auto sol = vrp::solve(problem, options(args.solve, parse_strategy(args.solve.strategy)));
  if (args.json) {
    nlohmann::json j;
    j["instance"] = inst.name;
    j["m"] = args.m;
    j["strategy"] = sol.strategy;
    j["seed"] = args.solve.seed;
    j["makespan"] = sol.makespan;
    j["lower_bound"] = sol.lower_bound;
    j["gap"] = sol.gap;
    j["total_cost"] = sol.total_cost;
    j["seconds"] = sol.seconds;
    j["iterations"] = sol.iterations;
    j["route_costs"] = sol.route_costs;
    auto routes = nlohmann::json::array();
    for (const auto& r : sol.routes) {
      auto jr = nlohmann::json::array({1});
      for (int x : r) jr.push_back(x + 1);
      jr.push_back(1);
      routes.push_back(jr);
    }
    j["routes"] = routes;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("%s, m = %d (%s, %.2f s, %lld iterations)\n", inst.name.c_str(), args.m,
              sol.strategy.c_str(), sol.seconds, static_cast<long long>(sol.iterations));
  std::printf("  makespan     %.4f\n", sol.makespan);
  std::printf("  lower bound  %.4f (gap %.2f %%%s)\n", sol.lower_bound, 100.0 * sol.gap,
              sol.proven_optimal ? ", optimal" : "");
  std::printf("  total        %.4f\n", sol.total_cost);
  for (std::size_t k = 0; k < sol.routes.size(); ++k)
    std::printf("  route %zu      %.4f (%zu nodes)\n", k + 1, sol.route_costs[k],
                sol.routes[k].size());
  return 0;
}

// ---------------------------------------------------------------------------------------------
struct BenchArgs {
  std::string dir;
  std::string ms = "2,3,5,7";
  std::string instances;  // empty = all
  std::string strategy = "minmax";
  std::string csv;
  SolveArgs solve;
};

struct BenchRow {
  std::string instance;
  int m = 0;
  double best_known = 0, hgs = 0;
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, sep);)
    if (!item.empty()) out.push_back(item);
  return out;
}

std::vector<BenchRow> read_best_known(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError(path + ": cannot open (vrp-bench needs DIR/best_known.csv)");
  std::string line;
  std::getline(f, line);
  const auto header = split(line, ',');
  auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw InputError(path + ":1: no column '" + name + "'");
    return static_cast<std::size_t>(it - header.begin());
  };
  const auto ci = col("instance"), cm = col("m"), cb = col("best_known"), ch = col("hgs_bisection");
  std::vector<BenchRow> rows;
  int lineno = 1;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.empty()) continue;
    const auto cells = split(line, ',');
    if (cells.size() <= std::max({ci, cm, cb, ch}))
      throw InputError(path + ":" + std::to_string(lineno) + ": too few columns");
    BenchRow r;
    try {
      r.instance = cells[ci];
      r.m = std::stoi(cells[cm]);
      r.best_known = std::stod(cells[cb]);
      r.hgs = std::stod(cells[ch]);
    } catch (const std::exception&) {
      throw InputError(path + ":" + std::to_string(lineno) +
                       ": m, best_known or hgs_bisection "
                       "is not a number");
    }
    rows.push_back(r);
  }
  return rows;
}

int run_bench(const BenchArgs& args, const GlobalOptions& global) {
  const auto rows = read_best_known((std::filesystem::path(args.dir) / "best_known.csv").string());
  std::vector<int> ms;
  for (const auto& s : split(args.ms, ',')) {
    try {
      ms.push_back(std::stoi(s));
    } catch (const std::exception&) {
      throw InputError("--m '" + args.ms + "': '" + s + "' is not an integer");
    }
  }
  const auto names = split(args.instances, ',');
  std::vector<std::string> strategies = args.strategy == "both"
                                            ? std::vector<std::string>{"minmax", "bisection"}
                                            : std::vector<std::string>{args.strategy};
  for (const auto& s : strategies) parse_strategy(s);

  std::printf("%-10s %3s %-9s %11s %11s %7s %11s %7s %8s\n", "instance", "m", "strategy", "ours",
              "best_known", "gap_%", "hgs_bisect", "gap_%", "time_s");
  std::ostringstream csv;
  csv << "instance,m,strategy,ours,best_known,gap_pct,hgs_bisection,gap_hgs_pct,lower_bound,"
         "time_s\n";
  std::map<std::string, std::vector<double>> gaps, gaps_hgs;
  for (const auto& row : rows) {
    if (std::find(ms.begin(), ms.end(), row.m) == ms.end()) continue;
    if (!names.empty() && std::find(names.begin(), names.end(), row.instance) == names.end())
      continue;
    const auto file = (std::filesystem::path(args.dir) / (row.instance + ".tsp")).string();
    const auto inst = vrp::read_tsplib(file);
    const auto problem = vrp::tsplib_problem(inst, row.m);
    for (const auto& s : strategies) {
      const auto sol = vrp::solve(problem, options(args.solve, parse_strategy(s)));
      const double gap = 100.0 * (sol.makespan - row.best_known) / row.best_known;
      const double gap_hgs = 100.0 * (sol.makespan - row.hgs) / row.hgs;
      gaps[s].push_back(gap);
      gaps_hgs[s].push_back(gap_hgs);
      std::printf("%-10s %3d %-9s %11.2f %11.2f %7.2f %11.2f %7.2f %8.2f\n", row.instance.c_str(),
                  row.m, s.c_str(), sol.makespan, row.best_known, gap, row.hgs, gap_hgs,
                  sol.seconds);
      std::fflush(stdout);
      char buf[256];
      std::snprintf(buf, sizeof buf, "%s,%d,%s,%.4f,%.2f,%.3f,%.2f,%.3f,%.4f,%.3f\n",
                    row.instance.c_str(), row.m, s.c_str(), sol.makespan, row.best_known, gap,
                    row.hgs, gap_hgs, sol.lower_bound, sol.seconds);
      csv << buf;
    }
  }
  for (const auto& s : strategies) {
    const auto& g = gaps[s];
    const auto& h = gaps_hgs[s];
    if (g.empty()) continue;
    double mean = 0, mean_h = 0;
    for (double v : g) mean += v;
    for (double v : h) mean_h += v;
    std::printf(
        "%s: %zu pairs, gap to best_known mean %.2f %% max %.2f %%; to hgs_bisection mean "
        "%.2f %% max %.2f %%\n",
        s.c_str(), g.size(), mean / g.size(), *std::max_element(g.begin(), g.end()),
        mean_h / h.size(), *std::max_element(h.begin(), h.end()));
  }
  if (!args.csv.empty()) {
    const std::string tmp = args.csv + ".tmp";
    {
      std::ofstream out(tmp);
      if (!out) throw InputError("--csv " + args.csv + ": cannot write");
      out << csv.str();
    }
    std::filesystem::rename(tmp, args.csv);
    if (!global.quiet) std::fprintf(stderr, "wrote %s\n", args.csv.c_str());
  }
  return 0;
}

const Registrar reg_vrp{
    {"vrp", [](CLI::App& app, const GlobalOptions&) {
       auto args = std::make_shared<VrpArgs>();
       auto* cmd = app.add_subcommand(
           "vrp", "min-max multi-vehicle routing of a TSPLIB file (depot = node 1)");
       cmd->add_option("file", args->file, "TSPLIB .tsp file (EUC_2D, CEIL_2D or EUC_3D)")
           ->required();
       cmd->add_option("--m", args->m, "number of vehicles")->required();
       cmd->add_option("--strategy", args->solve.strategy, "minmax, bisection or exact")
           ->capture_default_str();
       cmd->add_flag("--json", args->json, "print JSON (routes with TSPLIB ids, 1 = depot)");
       add_solve_args(*cmd, args->solve);
       return std::function<int()>([args] { return run_vrp(*args); });
     }}};

const Registrar reg_bench{
    {"vrp-bench", [](CLI::App& app, const GlobalOptions& global) {
       auto args = std::make_shared<BenchArgs>();
       auto* cmd = app.add_subcommand(
           "vrp-bench", "solve every instance of DIR/best_known.csv and compare (mTSPLib)");
       cmd->add_option("dir", args->dir, "folder with best_known.csv and the .tsp files")
           ->required();
       cmd->add_option("--m", args->ms, "comma-separated vehicle counts")->capture_default_str();
       cmd->add_option("--instances", args->instances, "comma-separated names (default all)");
       cmd->add_option("--strategy", args->strategy, "minmax, bisection or both")
           ->capture_default_str();
       cmd->add_option("--csv", args->csv, "also write the table to this CSV file");
       add_solve_args(*cmd, args->solve);
       const GlobalOptions* g = &global;
       return std::function<int()>([args, g] { return run_bench(*args, *g); });
     }}};

}  // namespace
}  // namespace sweepmap::cli
