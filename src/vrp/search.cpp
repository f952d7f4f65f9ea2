#include "search.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace sweepmap::vrp::detail {

std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9e3779b97f4a7c15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

Instance make_instance(const Problem& p, int neighbours) {
  Instance in;
  in.n = static_cast<int>(p.cost.rows());
  in.depot = p.depot;
  in.vehicles = p.vehicles;
  const int n = in.n;
  in.c.assign(static_cast<std::size_t>(n) * n, 0.0);
  double max_c = 1.0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      if (i != j) {
        in.c[static_cast<std::size_t>(i) * n + j] = p.cost(i, j);
        max_c = std::max(max_c, p.cost(i, j));
      }
  in.eps = 1e-10 * max_c;
  in.tw.resize(n);
  for (int i = 0; i < n; ++i) in.tw[i] = p.twin.empty() ? i : p.twin[i];
  in.task_of.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    if (i == in.depot || in.tw[i] < i) continue;
    in.task_of[i] = in.task_of[in.tw[i]] = static_cast<int>(in.task_node.size());
    in.task_node.push_back(i);
    if (in.tw[i] != i) in.has_twins = true;
  }
  const int T = in.tasks();
  const int G = std::max(1, std::min(neighbours, T - 1));
  in.neigh.assign(T, {});
  std::vector<std::pair<double, int>> cand;
  for (int t = 0; t < T; ++t) {
    cand.clear();
    const int x0 = in.task_node[t], x1 = in.tw[x0];
    for (int u = 0; u < T; ++u) {
      if (u == t) continue;
      const int y0 = in.task_node[u], y1 = in.tw[y0];
      double best = std::numeric_limits<double>::infinity();
      for (int x : {x0, x1})
        for (int y : {y0, y1}) best = std::min(best, in.d(x, y) + in.d(y, x));
      cand.emplace_back(best, u);
    }
    std::sort(cand.begin(), cand.end());
    for (int k = 0; k < std::min<int>(G, static_cast<int>(cand.size())); ++k)
      in.neigh[t].push_back(cand[k].second);
  }
  return in;
}

// ---------------------------------------------------------------------------------------------
// State

void State::init(const Instance& in, int routes) {
  r.assign(routes, Route{});
  for (auto& rt : r) rt.s = {in.depot, in.depot};
  route_of.assign(in.tasks(), -1);
  pos_of.assign(in.tasks(), -1);
  node_of.assign(in.tasks(), -1);
  for (int k = 0; k < routes; ++k) rebuild(in, k);
}

void State::rebuild(const Instance& in, int k) {
  Route& rt = r[k];
  const std::size_t m = rt.s.size();
  rt.F.resize(m);
  rt.R.resize(m);
  rt.F[0] = rt.R[0] = 0.0;
  for (std::size_t t = 0; t + 1 < m; ++t) {
    rt.F[t + 1] = rt.F[t] + in.d(rt.s[t], rt.s[t + 1]);
    rt.R[t + 1] = rt.R[t] + in.d(in.tw[rt.s[t + 1]], in.tw[rt.s[t]]);
  }
  for (std::size_t t = 1; t + 1 < m; ++t) {
    const int task = in.task_of[rt.s[t]];
    route_of[task] = k;
    pos_of[task] = static_cast<int>(t);
    node_of[task] = rt.s[t];
  }
}

void State::rebuild_all(const Instance& in) {
  std::fill(route_of.begin(), route_of.end(), -1);
  for (int k = 0; k < static_cast<int>(r.size()); ++k) rebuild(in, k);
}

double State::makespan() const {
  double m = 0.0;
  for (const auto& rt : r) m = std::max(m, rt.cost());
  return m;
}

double State::total() const {
  double s = 0.0;
  for (const auto& rt : r) s += rt.cost();
  return s;
}

// ---------------------------------------------------------------------------------------------
// Objective

namespace {

double excess(double c, double cap) {
  return c > cap ? c - cap : 0.0;
}

Score score_with(const Instance& in, const State& st, const Objective& obj, int A, double ca, int B,
                 double cb) {
  Score s;
  const int K = static_cast<int>(st.r.size());
  auto cost = [&](int k) { return k == A ? ca : (k == B ? cb : st.r[k].cost()); };
  if (obj.kind == Objective::MinMax) {
    for (int k = 0; k < K; ++k) {
      const double c = cost(k);
      s.a = std::max(s.a, c);
      s.b += c;
    }
    for (int k = 0; k < K; ++k)
      if (cost(k) >= s.a - in.eps) ++s.cnt;
  } else {
    for (int k = 0; k < K; ++k) {
      const double c = cost(k);
      s.a += excess(c, obj.cap);
      s.b += c;
    }
  }
  return s;
}

}  // namespace

Score score_of(const Instance& in, const State& st, const Objective& obj) {
  return score_with(in, st, obj, -1, 0.0, -1, 0.0);
}

bool better(const Score& x, const Score& y, double eps) {
  if (x.a < y.a - eps) return true;
  if (x.a > y.a + eps) return false;
  if (x.cnt != y.cnt) return x.cnt < y.cnt;
  return x.b < y.b - eps;
}

// ---------------------------------------------------------------------------------------------
// Segments: a new route is a concatenation of pieces of existing routes, each possibly run
// backwards (nodes replaced by their twins), so every move is costed in O(1).

namespace {

struct Seg {
  const Route* r;
  int i, j;
  bool rev;
};

// The pieces of a new route and its cost, summed as they are added (one matrix look-up per
// junction), so costing a move touches no memory beyond the routes' ends and prefix sums.
struct Path {
  explicit Path(const Instance& instance) : in(&instance) {}
  const Instance* in;
  Seg g[5];
  int n = 0;
  int last = -1;  // last node so far
  double cost = 0.0;
  [[gnu::always_inline]] Path& add(const Route& r, int i, int j, bool rev = false) {
    if (i > j) return *this;
    g[n++] = Seg{&r, i, j, rev};
    const int* s = r.s.data();
    cost += rev ? r.R[j] - r.R[i] : r.F[j] - r.F[i];
    const int first = rev ? in->tw[s[j]] : s[i];
    if (last >= 0) cost += in->d(last, first);
    last = rev ? in->tw[s[i]] : s[j];
    return *this;
  }
};

void build_path(const Instance& in, const Path& p, std::vector<int>& out) {
  out.clear();
  for (int k = 0; k < p.n; ++k) {
    const Seg& g = p.g[k];
    if (!g.rev)
      for (int t = g.i; t <= g.j; ++t) out.push_back(g.r->s[t]);
    else
      for (int t = g.j; t >= g.i; --t) out.push_back(in.tw[g.r->s[t]]);
  }
}

class LocalSearch {
 public:
  LocalSearch(const Instance& in, State& st, const Objective& obj)
      : in_(in),
        st_(st),
        obj_(obj),
        cur_(score_of(in, st, obj)),
        route_stamp_(st.r.size(), 0),
        tested_(in.tasks(), -1) {}

  int run(std::mt19937_64& rng, int max_passes, const std::vector<char>* focus) {
    const int T = in_.tasks();
    std::vector<int> order(T);
    std::iota(order.begin(), order.end(), 0);
    if (focus) {
      focused_ = true;
      dirty_ = *focus;
      dirty_.resize(T, 1);
      links_.resize(T);
      for (int k = 0; k < static_cast<int>(st_.r.size()); ++k) save_links(k);
    }
    int moves = 0;
    for (int pass = 0; pass < max_passes; ++pass) {
      if (focused_) {
        order.clear();
        for (int t = 0; t < T; ++t)
          if (dirty_[t]) {
            order.push_back(t);
            dirty_[t] = 0;
          }
        if (order.empty()) break;
      }
      std::shuffle(order.begin(), order.end(), rng);
      int improved = 0;
      for (int t : order)
        if (st_.route_of[t] >= 0)
          for (int rep = 0; rep < 64 && improve_task(t); ++rep) ++improved;
      moves += improved;
      if (improved == 0 && !focused_) break;
    }
    return moves;
  }

 private:
  // Applies the move if it improves the objective. B < 0: only route A changes.
  // `known_ca` >= 0: the cost of `pa`, already known.
  // A move inside route A: applied if it shortens A.
  [[gnu::always_inline]] bool try_path(int A, const Path& pa) {
    if (!(pa.cost < st_.r[A].cost() - in_.eps)) return false;
    commit(A, pa, -1, pa);
    return true;
  }

  // A route pushed above the makespan can only make a MinMax score worse: such a move is
  // rejected before the other route is costed.
  bool hopeless(double ca) const { return obj_.kind == Objective::MinMax && ca > cur_.a + in_.eps; }

  // Whether the move giving route A the cost ca and route B the cost cb improves the objective.
  [[gnu::always_inline]] bool accept(int A, double ca, int B, double cb) const {
    const double oa = st_.r[A].cost();
    if (hopeless(ca)) return false;
    const double ob = st_.r[B].cost();
    if (obj_.kind == Objective::MinMax) {
      if (!(ca + cb < oa + ob - in_.eps) && !(std::max(ca, cb) < std::max(oa, ob) - in_.eps))
        return false;
      if (std::max(ca, cb) > cur_.a + in_.eps) return false;
      if (!better_with(A, ca, B, cb)) return false;
    } else {
      const double dex =
          excess(ca, obj_.cap) + excess(cb, obj_.cap) - excess(oa, obj_.cap) - excess(ob, obj_.cap);
      if (!(dex < -in_.eps || (dex <= in_.eps && ca + cb < oa + ob - in_.eps))) return false;
    }
    return true;
  }

  // Applies the move A -> pa, B -> pb if it improves the objective.
  [[gnu::always_inline]] bool try_paths(int A, const Path& pa, int B, const Path& pb) {
    if (!accept(A, pa.cost, B, pb.cost)) return false;
    commit(A, pa, B, pb);
    return true;
  }

  [[gnu::noinline]] bool better_with(int A, double ca, int B, double cb) const {
    return better(score_with(in_, st_, obj_, A, ca, B, cb), cur_, in_.eps);
  }

  // Replaces route A by `pa` (and route B by `pb` when B >= 0).
  [[gnu::noinline]] void commit(int A, const Path& pa, int B, const Path& pb) {
    build_path(in_, pa, tmp_a_);
    if (B >= 0) build_path(in_, pb, tmp_b_);
    st_.r[A].s.swap(tmp_a_);
    st_.rebuild(in_, A);
    if (B >= 0) {
      st_.r[B].s.swap(tmp_b_);
      st_.rebuild(in_, B);
    }
    applied(A, B);
  }

  // Bookkeeping after a move changed route A (and B if >= 0): the score, the routes' stamps and
  // the stamp of the last change of the makespan or of the number of routes at it.
  void applied(int A, int B) {
    const Score old = cur_;
    cur_ = score_of(in_, st_, obj_);
    ++clock_;
    route_stamp_[A] = clock_;
    if (B >= 0) route_stamp_[B] = clock_;
    if (old.a != cur_.a || old.cnt != cur_.cnt) top_stamp_ = clock_;
    if (!focused_) return;
    mark_changed(A);
    if (B >= 0) mark_changed(B);
    if (obj_.kind == Objective::MinMax && old.a != cur_.a)  // a new makespan route: rescan it
      for (int k = 0; k < static_cast<int>(st_.r.size()); ++k)
        if (st_.r[k].cost() >= cur_.a - in_.eps)
          for (int p = 1; p <= st_.r[k].size(); ++p) dirty_[in_.task_of[st_.r[k].s[p]]] = 1;
  }

  // Focused mode: each task's (predecessor, node, successor) as last seen, to flag the tasks a
  // move gave new links.
  struct Links {
    int prev = -1, node = -1, next = -1;
    bool operator==(const Links&) const = default;
  };
  Links links_at(const Route& r, int p) const { return {r.s[p - 1], r.s[p], r.s[p + 1]}; }
  void save_links(int k) {
    const Route& r = st_.r[k];
    for (int p = 1; p <= r.size(); ++p) links_[in_.task_of[r.s[p]]] = links_at(r, p);
  }
  void mark_changed(int k) {
    const Route& r = st_.r[k];
    for (int p = 1; p <= r.size(); ++p) {
      const int t = in_.task_of[r.s[p]];
      const Links l = links_at(r, p);
      if (!(l == links_[t])) {
        links_[t] = l;
        dirty_[t] = 1;
      }
    }
  }

  // True when every move of task t between routes A and B (B == A: inside A) was rejected in
  // t's last complete scan and cannot be accepted now: neither route changed since, and for
  // MinMax either the makespan and its count did not change or neither route is at the makespan
  // (the objective never gets worse during the search, so a move between two routes below the
  // makespan is accepted exactly when it lowers their total, as it was then). Skipping such
  // moves leaves the search's path unchanged.
  bool unchanged(int t, int A, int B) const {
    const std::int64_t when = tested_[t];
    if (when < 0 || route_stamp_[A] > when || route_stamp_[B] > when) return false;
    if (A == B || obj_.kind != Objective::MinMax || top_stamp_ <= when) return true;
    return std::max(st_.r[A].cost(), st_.r[B].cost()) < cur_.a - in_.eps;
  }

  bool revs(int len) const { return len > 1 || in_.has_twins; }

  // Moves the segment a[i..e] of route A into route B (B != A) after position p.
  bool relocate(int A, int i, int e, int B, int p) {
    const Route &a = st_.r[A], &b = st_.r[B];
    const int nA = a.size(), nB = b.size();
    // Route A without the segment: the same for every destination, so computed once.
    const double ca = removal_[e - i] >= 0
                          ? removal_[e - i]
                          : (removal_[e - i] = a.F[i - 1] + in_.d(a.s[i - 1], a.s[e + 1]) +
                                               a.F[nA + 1] - a.F[e + 1]);
    for (bool rev : {false, true}) {
      if (rev && !revs(e - i + 1)) continue;
      if (hopeless(ca)) return false;
      Path pb(in_);
      pb.add(b, 0, p).add(a, i, e, rev).add(b, p + 1, nB + 1);
      if (accept(A, ca, B, pb.cost)) {
        Path pa(in_);
        commit(A, pa.add(a, 0, i - 1).add(a, e + 1, nA + 1), B, pb);
        return true;
      }
    }
    return false;
  }

  // Both kinds of 2-opt* between A cut after ci and B cut after cj.
  bool two_opt_star(int A, int ci, int B, int cj) {
    const Route &a = st_.r[A], &b = st_.r[B];
    const int nA = a.size(), nB = b.size();
    {
      Path pa(in_);
      pa.add(a, 0, ci).add(b, cj + 1, nB + 1);
      if (!hopeless(pa.cost)) {
        Path pb(in_);
        pb.add(b, 0, cj).add(a, ci + 1, nA + 1);
        if (try_paths(A, pa, B, pb)) return true;
      }
    }
    Path pa(in_);
    pa.add(a, 0, ci).add(b, 0, cj, true);
    if (hopeless(pa.cost)) return false;
    Path pb(in_);
    pb.add(a, ci + 1, nA + 1, true).add(b, cj + 1, nB + 1);
    return try_paths(A, pa, B, pb);
  }

  bool inter(int A, int i, int B, int j) {
    const Route &a = st_.r[A], &b = st_.r[B];
    const int nA = a.size(), nB = b.size();
    for (int L = 1; L <= 3 && i + L - 1 <= nA; ++L)
      for (int p : {j, j - 1})
        if (relocate(A, i, i + L - 1, B, p)) return true;
    for (int La = 1; La <= 2 && i + La - 1 <= nA; ++La)
      for (int Lb = 1; Lb <= 2 && j + Lb - 1 <= nB; ++Lb)
        for (bool ra : {false, true}) {
          if (ra && !revs(La)) continue;
          for (bool rb : {false, true}) {
            if (rb && !revs(Lb)) continue;
            const int ea = i + La - 1, eb = j + Lb - 1;
            Path pa(in_);
            pa.add(a, 0, i - 1).add(b, j, eb, rb).add(a, ea + 1, nA + 1);
            if (hopeless(pa.cost)) continue;
            Path pb(in_);
            pb.add(b, 0, j - 1).add(a, i, ea, ra).add(b, eb + 1, nB + 1);
            if (try_paths(A, pa, B, pb)) return true;
          }
        }
    if (two_opt_star(A, i, B, j)) return true;
    return two_opt_star(A, i - 1, B, j - 1);
  }

  // Segment a[i..e] moved after position p of the same route.
  bool intra_relocate(int A, int i, int e, int p) {
    const Route& a = st_.r[A];
    const int n = a.size();
    if (p >= i - 1 && p <= e) return false;
    for (bool rev : {false, true}) {
      if (rev && !revs(e - i + 1)) continue;
      Path pa(in_);
      if (p < i - 1)
        pa.add(a, 0, p).add(a, i, e, rev).add(a, p + 1, i - 1).add(a, e + 1, n + 1);
      else
        pa.add(a, 0, i - 1).add(a, e + 1, p).add(a, i, e, rev).add(a, p + 1, n + 1);
      if (try_path(A, pa)) return true;
    }
    return false;
  }

  bool reverse(int A, int i, int j) {  // reverse a[i..j], 1 <= i <= j <= n
    const Route& a = st_.r[A];
    if (i > j || (i == j && !in_.has_twins)) return false;
    Path pa(in_);
    pa.add(a, 0, i - 1).add(a, i, j, true).add(a, j + 1, a.size() + 1);
    return try_path(A, pa);
  }

  bool intra(int A, int i, int j) {
    const Route& a = st_.r[A];
    const int n = a.size();
    for (int L = 1; L <= 3 && i + L - 1 <= n; ++L)
      for (int p : {j, j - 1})
        if (intra_relocate(A, i, i + L - 1, p)) return true;
    if (j > i) {
      if (reverse(A, i + 1, j) || reverse(A, i, j - 1)) return true;
    } else {
      if (reverse(A, j + 1, i) || reverse(A, j, i - 1)) return true;
    }
    const int lo = std::min(i, j), hi = std::max(i, j);
    if (hi - lo >= 2)
      for (bool r1 : {false, true})
        for (bool r2 : {false, true}) {
          if ((r1 || r2) && !in_.has_twins) continue;
          Path pa(in_);
          pa.add(a, 0, lo - 1).add(a, hi, hi, r1).add(a, lo + 1, hi - 1).add(a, lo, lo, r2);
          pa.add(a, hi + 1, n + 1);
          if (try_path(A, pa)) return true;
        }
    return false;
  }

  bool improve_task(int t) {
    if (!scan_task(t)) {
      tested_[t] = clock_;
      return false;
    }
    return true;
  }

  bool scan_task(int t) {
    const int A = st_.route_of[t], i = st_.pos_of[t];
    removal_[0] = removal_[1] = removal_[2] = -1.0;
    const int nA = st_.r[A].size();
    const bool same_a = unchanged(t, A, A);
    if (in_.has_twins && !same_a && reverse(A, i, i)) return true;
    for (int w : in_.neigh[t]) {
      const int B = st_.route_of[w];
      if (B < 0 || unchanged(t, A, B)) continue;
      const int j = st_.pos_of[w];
      if (B != A ? inter(A, i, B, j) : intra(A, i, j)) return true;
    }
    // Next to the depots: the first and last positions of every route, empty ones included.
    if (!same_a)
      for (int L = 1; L <= 3 && i + L - 1 <= nA; ++L)
        for (int p : {0, nA})
          if (intra_relocate(A, i, i + L - 1, p)) return true;
    for (int B = 0; B < static_cast<int>(st_.r.size()); ++B) {
      if (B == A || unchanged(t, A, B)) continue;
      const int nB = st_.r[B].size();
      for (int L = 1; L <= 3 && i + L - 1 <= nA; ++L) {
        if (relocate(A, i, i + L - 1, B, 0)) return true;
        if (nB > 0 && relocate(A, i, i + L - 1, B, nB)) return true;
      }
      if (two_opt_star(A, i, B, 0) || two_opt_star(A, i - 1, B, 0)) return true;
      if (nB > 0 && (two_opt_star(A, i, B, nB) || two_opt_star(A, i - 1, B, nB))) return true;
    }
    return false;
  }

  const Instance& in_;
  State& st_;
  const Objective& obj_;
  Score cur_;
  std::vector<int> tmp_a_, tmp_b_;
  std::vector<std::int64_t> route_stamp_;   // clock_ when each route last changed
  std::vector<std::int64_t> tested_;        // clock_ of each task's last scan without a move, or -1
  std::int64_t clock_ = 0;                  // moves applied so far
  std::int64_t top_stamp_ = 0;              // clock_ when the makespan or its count last changed
  bool focused_ = false;                    // scan only the dirty tasks
  std::vector<char> dirty_;                 // focused mode: tasks to scan in the next pass
  std::vector<Links> links_;                // focused mode: each task's links as last seen
  double removal_[3] = {-1.0, -1.0, -1.0};  // cost of route A without a[i..i+L-1], by L - 1
};

}  // namespace

int local_search(const Instance& in, State& st, const Objective& obj, std::mt19937_64& rng,
                 int max_passes, const std::vector<char>* focus) {
  LocalSearch ls(in, st, obj);
  return ls.run(rng, max_passes, focus);
}

std::vector<char> changed_tasks(const Instance& in, const State& before, const State& after) {
  const int T = in.tasks();
  std::vector<int> prev(T, -1), next(T, -1), node(T, -1);
  for (const Route& r : before.r)
    for (int p = 1; p <= r.size(); ++p) {
      const int t = in.task_of[r.s[p]];
      prev[t] = r.s[p - 1];
      node[t] = r.s[p];
      next[t] = r.s[p + 1];
    }
  std::vector<char> out(T, 1);
  for (const Route& r : after.r)
    for (int p = 1; p <= r.size(); ++p) {
      const int t = in.task_of[r.s[p]];
      out[t] = prev[t] != r.s[p - 1] || node[t] != r.s[p] || next[t] != r.s[p + 1];
    }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Ruin and recreate

void remove_tasks(const Instance& in, State& st, const std::vector<int>& tasks) {
  std::vector<char> touched(st.r.size(), 0), gone(in.tasks(), 0);
  for (int t : tasks) {
    if (st.route_of[t] < 0) continue;
    touched[st.route_of[t]] = 1;
    gone[t] = 1;
  }
  for (int k = 0; k < static_cast<int>(st.r.size()); ++k) {
    if (!touched[k]) continue;
    auto& s = st.r[k].s;
    s.erase(
        std::remove_if(s.begin() + 1, s.end() - 1, [&](int x) { return gone[in.task_of[x]] != 0; }),
        s.end() - 1);
    st.rebuild(in, k);
  }
  for (int t : tasks) st.route_of[t] = -1;
}

bool insert_tasks(const Instance& in, State& st, const std::vector<int>& tasks, double cap,
                  bool strict, std::mt19937_64& rng) {
  constexpr double kPenalty = 4.0;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int t : tasks) {
    const int x0 = in.task_node[t], x1 = in.tw[x0];
    double best = std::numeric_limits<double>::infinity();
    int bk = -1, bp = -1, bx = -1;
    for (int k = 0; k < static_cast<int>(st.r.size()); ++k) {
      const Route& rt = st.r[k];
      const double c0 = rt.cost();
      for (int p = 0; p <= rt.size(); ++p) {
        if (bk >= 0 && U(rng) < 0.01) continue;  // blink: a little randomness
        const int a = rt.s[p], b = rt.s[p + 1];
        for (int v = 0; v < (x1 == x0 ? 1 : 2); ++v) {
          const int x = v == 0 ? x0 : x1;
          const double delta = in.d(a, x) + in.d(x, b) - in.d(a, b);
          const double nc = c0 + delta;
          if (strict && nc > cap + in.eps) continue;
          const double sc = delta + kPenalty * (excess(nc, cap) - excess(c0, cap));
          if (sc < best) {
            best = sc;
            bk = k;
            bp = p;
            bx = x;
          }
        }
      }
    }
    if (bk < 0) return false;
    auto& s = st.r[bk].s;
    s.insert(s.begin() + bp + 1, bx);
    st.rebuild(in, bk);
  }
  return true;
}

namespace {

std::vector<int> ruin(const Instance& in, const State& st, std::mt19937_64& rng) {
  const int T = in.tasks();
  std::uniform_real_distribution<double> U(0.0, 1.0);
  // Seed task: half of the time on the makespan route (the one that matters).
  int seed = static_cast<int>(rng() % T);
  if (U(rng) < 0.5) {
    int km = 0;
    for (int k = 1; k < static_cast<int>(st.r.size()); ++k)
      if (st.r[k].cost() > st.r[km].cost()) km = k;
    const auto& s = st.r[km].s;
    if (s.size() > 2) seed = in.task_of[s[1 + rng() % (s.size() - 2)]];
  }
  const int qmax = std::max(2, std::min(T, std::min(40, T / 4 + 4)));
  const int q = std::min(T, 2 + static_cast<int>(rng() % (qmax - 1)));
  std::vector<int> removed{seed};
  std::vector<char> taken(T, 0);
  taken[seed] = 1;
  // Candidates in order of closeness to the seed (neighbour list, then anything).
  std::vector<int> order = in.neigh[seed];
  if (static_cast<int>(order.size()) < q) {
    for (int t = 0; t < T; ++t)
      if (t != seed && std::find(order.begin(), order.end(), t) == order.end()) order.push_back(t);
  }
  if (U(rng) < 0.5) {  // radial: the q closest tasks
    for (int t : order) {
      if (static_cast<int>(removed.size()) >= q) break;
      removed.push_back(t);
    }
    return removed;
  }
  // Strings: from each route met in order of closeness, a run of consecutive tasks.
  std::vector<char> route_done(st.r.size(), 0);
  std::vector<int> centres{seed};
  centres.insert(centres.end(), order.begin(), order.end());
  removed.clear();
  std::fill(taken.begin(), taken.end(), 0);
  for (int t : centres) {
    if (static_cast<int>(removed.size()) >= q) break;
    const int k = st.route_of[t];
    if (k < 0 || route_done[k]) continue;
    route_done[k] = 1;
    const int n = st.r[k].size();
    const int len = 1 + static_cast<int>(rng() % std::max(1, std::min(n, q / 2 + 1)));
    const int pos = st.pos_of[t];
    const int start = std::max(1, std::min(pos - static_cast<int>(rng() % len), n - len + 1));
    for (int p = start; p < start + len && p <= n; ++p) {
      const int task = in.task_of[st.r[k].s[p]];
      if (!taken[task]) {
        taken[task] = 1;
        removed.push_back(task);
      }
    }
  }
  return removed;
}

void order_for_insertion(const Instance& in, std::vector<int>& tasks, std::mt19937_64& rng) {
  const int mode = static_cast<int>(rng() % 3);
  auto far = [&](int t) {
    const int x = in.task_node[t];
    return in.d(in.depot, x) + in.d(x, in.depot);
  };
  if (mode == 0)
    std::shuffle(tasks.begin(), tasks.end(), rng);
  else if (mode == 1)
    std::sort(tasks.begin(), tasks.end(), [&](int a, int b) { return far(a) > far(b); });
  else
    std::sort(tasks.begin(), tasks.end(), [&](int a, int b) { return far(a) < far(b); });
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Construction: giant tour (nearest neighbour + local search), optimal min-max split.

State construct(const Instance& in, int routes, std::mt19937_64& rng) {
  const int T = in.tasks();
  State g;
  g.init(in, 1);
  std::vector<char> used(T, 0);
  int last = in.depot;
  for (int step = 0; step < T; ++step) {
    double best = std::numeric_limits<double>::infinity();
    int bx = -1;
    for (int t = 0; t < T; ++t) {
      if (used[t]) continue;
      for (int x : {in.task_node[t], in.tw[in.task_node[t]]})
        if (in.d(last, x) < best) {
          best = in.d(last, x);
          bx = x;
        }
    }
    used[in.task_of[bx]] = 1;
    g.r[0].s.insert(g.r[0].s.end() - 1, bx);
    last = bx;
  }
  g.rebuild(in, 0);
  local_search(in, g, Objective{}, rng);

  // best[k][j]: smallest makespan covering the first j tour tasks with k routes.
  const Route& tour = g.r[0];
  const int K = routes;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<std::vector<double>> best(K + 1, std::vector<double>(T + 1, inf));
  std::vector<std::vector<int>> from(K + 1, std::vector<int>(T + 1, 0));
  best[0][0] = 0.0;
  auto seg = [&](int i, int j) {  // tour positions i..j (1-based)
    return in.d(in.depot, tour.s[i]) + tour.F[j] - tour.F[i] + in.d(tour.s[j], in.depot);
  };
  for (int k = 1; k <= K; ++k)
    for (int j = 0; j <= T; ++j) {
      best[k][j] = best[k - 1][j];
      from[k][j] = j;  // this route empty
      for (int i = 1; i <= j; ++i) {
        const double v = std::max(best[k - 1][i - 1], seg(i, j));
        if (v < best[k][j] - in.eps) {
          best[k][j] = v;
          from[k][j] = i - 1;
        }
      }
    }
  State st;
  st.init(in, K);
  int j = T;
  for (int k = K; k >= 1; --k) {
    const int i = from[k][j];
    auto& s = st.r[k - 1].s;
    for (int p = i + 1; p <= j; ++p) s.insert(s.end() - 1, tour.s[p]);
    j = i;
  }
  st.rebuild_all(in);
  return st;
}

// ---------------------------------------------------------------------------------------------
// Iterated local search

// Share of the rounds that squeeze (see below); 0.5 measured better than 0 on rat99 (m = 2, 5).
static double squeeze_probability() {
  return 0.5;
}

State iterated_local_search(const Instance& in, const State& start, const Objective& obj,
                            const Limits& limits, std::uint64_t seed, std::int64_t& iterations,
                            double start_temperature) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  State cur = start;
  local_search(in, cur, obj, rng);
  Score cs = score_of(in, cur, obj);
  State best = cur;
  Score bs = cs;
  iterations = 0;
  if (in.tasks() == 0) return best;
  const int K = static_cast<int>(cur.r.size());
  auto f = [&](const Score& s) {
    return obj.kind == Objective::MinMax ? s.a + 1e-2 * s.b / K : s.b + 10.0 * s.a;
  };
  const double f0 = std::max(f(cs), 1e-12);
  const double t_start = start_temperature * f0 * (obj.kind == Objective::MinMax ? 1.0 : 0.3);
  const double t_end = t_start * 0.01;
  const auto t0 = std::chrono::steady_clock::now();
  const bool timed = limits.deadline != std::chrono::steady_clock::time_point::max();
  const double span_s = timed ? std::chrono::duration<double>(limits.deadline - t0).count() : 0.0;
  while (true) {
    if (limits.max_iterations >= 0 && iterations >= limits.max_iterations) break;
    const auto now = std::chrono::steady_clock::now();
    if (timed && now >= limits.deadline) break;
    if (bs.a <= limits.stop_at + in.eps) break;
    double progress = 0.0;
    if (limits.max_iterations > 0)
      progress = static_cast<double>(iterations) / static_cast<double>(limits.max_iterations);
    if (timed && span_s > 0)
      progress = std::max(progress, std::chrono::duration<double>(now - t0).count() / span_s);
    const double temp = t_start * std::pow(t_end / t_start, std::min(1.0, progress));
    ++iterations;

    State s = cur;
    std::vector<int> removed = ruin(in, s, rng);
    remove_tasks(in, s, removed);
    order_for_insertion(in, removed, rng);
    const bool squeeze = obj.kind == Objective::MinMax && U(rng) < squeeze_probability();
    // Squeeze: aim every route below a cap a little under the current makespan (total cost
    // above the cap first), which moves all the longest routes at once; then polish.
    const double cap = squeeze ? cs.a * (1.0 - 0.03 * U(rng)) : cs.a;
    insert_tasks(in, s, removed, obj.kind == Objective::MinMax ? cap : obj.cap, false, rng);
    Score ss;
    double threshold = 0.0;  // simulated-annealing threshold on f
    if (limits.focused) {
      // The squeeze moves tasks off every long route at once, wherever they are: a full search
      // (focused, it left eil51 m = 2 at 224.8-227.2 in 3 of 5 seeds instead of 222.7). The
      // search on the objective then looks around what ruin, recreate and squeeze changed.
      if (squeeze) local_search(in, s, Objective{Objective::CapTotal, cap}, rng);
      std::vector<char> focus = changed_tasks(in, cur, s);
      local_search(in, s, obj, rng, 1000, &focus);
      ss = score_of(in, s, obj);
      threshold = f(cs) - temp * std::log(std::max(U(rng), 1e-300));
      // A candidate good enough to be kept is polished by a full local search first, so every
      // kept solution is a local optimum over all tasks (the focused search alone misses moves
      // its changes made possible elsewhere, e.g. between two routes it shortened).
      if (f(ss) < threshold || better(ss, bs, in.eps)) {
        local_search(in, s, obj, rng);
        ss = score_of(in, s, obj);
      }
    } else {
      if (squeeze) local_search(in, s, Objective{Objective::CapTotal, cap}, rng);
      local_search(in, s, obj, rng);
      ss = score_of(in, s, obj);
    }
    if (better(ss, bs, in.eps)) {
      best = s;
      bs = ss;
    }
    if (!limits.focused) threshold = f(cs) - temp * std::log(std::max(U(rng), 1e-300));
    if (f(ss) < threshold) {
      cur = std::move(s);
      cs = ss;
    }
  }
  return best;
}

void send_drones_home(const Instance& in, State& st, double tolerance, std::mt19937_64& rng) {
  const int K = static_cast<int>(st.r.size());
  while (true) {
    int used = 0, kmin = -1;
    for (int k = 0; k < K; ++k) {
      if (st.r[k].size() == 0) continue;
      ++used;
      if (kmin < 0 || st.r[k].cost() < st.r[kmin].cost()) kmin = k;
    }
    if (used < 2) return;
    const double cap = st.makespan() * (1.0 + tolerance) + in.eps;
    // Keep only the other non-empty routes, so the local search cannot refill an empty one.
    State s = st;
    std::vector<int> tasks;
    for (int p = 1; p <= s.r[kmin].size(); ++p) tasks.push_back(in.task_of[s.r[kmin].s[p]]);
    std::vector<Route> kept;
    for (int k = 0; k < K; ++k)
      if (k != kmin && s.r[k].size() > 0) kept.push_back(std::move(s.r[k]));
    s.r = std::move(kept);
    s.rebuild_all(in);
    if (!insert_tasks(in, s, tasks, cap, true, rng)) return;
    local_search(in, s, Objective{}, rng);
    if (s.makespan() > cap) return;
    while (static_cast<int>(s.r.size()) < K) {
      s.r.push_back(Route{});
      s.r.back().s = {in.depot, in.depot};
    }
    s.rebuild_all(in);
    st = std::move(s);
  }
}

}  // namespace sweepmap::vrp::detail
