// IdTable: what a reader keeps per robot id, found by an index and walked in id order.
#include <doctest/doctest.h>

#include <vector>

#include "jetswarm/bus/id_table.hpp"

using jetswarm::bus::IdTable;

namespace {

std::vector<int> ids_of(const IdTable<double>& t) { return {t.ids().begin(), t.ids().end()}; }

}  // namespace

TEST_CASE("IdTable: added in any order, it is walked in id order with each value beside its id") {
  IdTable<double> t;
  *t.find_or_add(7) = 7.5;
  *t.find_or_add(2) = 2.5;
  *t.find_or_add(300) = 300.5;
  *t.find_or_add(5) = 5.5;
  CHECK(ids_of(t) == std::vector<int>{2, 5, 7, 300});
  CHECK(std::vector<double>(t.values().begin(), t.values().end()) == std::vector<double>{2.5, 5.5, 7.5, 300.5});
  REQUIRE(t.find(300));
  CHECK(*t.find(300) == 300.5);
  CHECK(*t.find(2) == 2.5);
}

TEST_CASE("IdTable: find_or_add gives the existing entry and adds a value-initialised one") {
  IdTable<double> t;
  CHECK(*t.find_or_add(4) == 0.0);
  *t.find(4) = 1.0;
  CHECK(*t.find_or_add(4) == 1.0);
  CHECK(t.size() == 1);
}

TEST_CASE("IdTable: ids never added, beyond the index or below it, are absent") {
  IdTable<double> t;
  CHECK(t.find(0) == nullptr);
  t.find_or_add(10);
  CHECK(t.find(3) == nullptr);   // inside the index, never added
  CHECK(t.find(11) == nullptr);  // beyond the index
  CHECK_FALSE(t.contains(3));
  CHECK(t.contains(10));
}

TEST_CASE("IdTable: ids outside uint16 are refused without adding anything") {
  IdTable<double> t;
  CHECK(t.find_or_add(-1) == nullptr);
  CHECK(t.find_or_add(IdTable<double>::kMaxId + 1) == nullptr);
  CHECK(t.find(-1) == nullptr);
  CHECK(t.find(1 << 20) == nullptr);
  CHECK_FALSE(t.erase(-5));
  CHECK(t.empty());
  REQUIRE(t.find_or_add(IdTable<double>::kMaxId) != nullptr);  // the largest id is one
  CHECK(t.contains(IdTable<double>::kMaxId));
}

TEST_CASE("IdTable: erase removes one entry and the others are still found") {
  IdTable<double> t;
  for (int id : {1, 2, 3, 4}) *t.find_or_add(id) = id;
  CHECK(t.erase(2));
  CHECK_FALSE(t.erase(2));
  CHECK(ids_of(t) == std::vector<int>{1, 3, 4});
  CHECK(*t.find(3) == 3.0);
  CHECK(*t.find(4) == 4.0);
  CHECK(t.find(2) == nullptr);
  *t.find_or_add(2) = 20.0;  // back again, in its place
  CHECK(ids_of(t) == std::vector<int>{1, 2, 3, 4});
  CHECK(*t.find(2) == 20.0);
}

TEST_CASE("IdTable: erase_if sees every entry once in id order, may change those it keeps") {
  IdTable<double> t;
  for (int id : {9, 1, 5, 3, 7}) *t.find_or_add(id) = id;
  std::vector<int> visited;
  t.erase_if([&](int id, double& v) {
    visited.push_back(id);
    v += 100.0;
    return id == 3 || id == 9;
  });
  CHECK(visited == std::vector<int>{1, 3, 5, 7, 9});
  CHECK(ids_of(t) == std::vector<int>{1, 5, 7});
  CHECK(*t.find(5) == 105.0);
  CHECK(*t.find(7) == 107.0);
  CHECK(t.find(3) == nullptr);
  CHECK(t.find(9) == nullptr);
  t.erase_if([](int, double&) { return false; });
  CHECK(t.size() == 3);
}
