// Tests of the GTSPLIB reader.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "active_mvs/planning/gtsp_io.h"

namespace active_mvs {
namespace planning {
namespace {

bool parse(const std::string& text, GtspInstance* inst, std::string* error) {
  std::istringstream in(text);
  return parseGtsplib(in, "test.gtsp", inst, error);
}

const char* kEuc =
    "NAME : tiny\n"
    "TYPE : GTSP\n"
    "DIMENSION : 4\n"
    "GTSP_SETS : 2\n"
    "EDGE_WEIGHT_TYPE : EUC_2D\n"
    "NODE_COORD_SECTION\n"
    "1 0 0\n"
    "2 3 4\n"
    "3 1 1\n"
    "4 10 0\n"
    "GTSP_SET_SECTION\n"
    "1 1 3 -1\n"
    "2 2 4 -1\n"
    "EOF\n";

TEST(GtspIo, ParsesEuc2d) {
  GtspInstance inst;
  std::string error;
  ASSERT_TRUE(parse(kEuc, &inst, &error)) << error;
  EXPECT_EQ(inst.name, "tiny");
  const GtspProblem& p = inst.problem;
  EXPECT_EQ(p.num_nodes, 4);
  ASSERT_EQ(p.clusters.size(), 2u);
  EXPECT_EQ(p.clusters[0], (std::vector<int>{0, 2}));
  EXPECT_EQ(p.clusters[1], (std::vector<int>{1, 3}));
  EXPECT_EQ(p.cost(0, 1), 5.0);
  EXPECT_EQ(p.cost(0, 2), 1.0);  // nint(sqrt(2))
  EXPECT_EQ(p.cost(2, 3), 9.0);  // nint(9.055)
  EXPECT_EQ(p.cost(1, 0), 5.0);
}

TEST(GtspIo, ParsesExplicitUpperDiagRowAndFullMatrix) {
  const std::string head =
      "NAME: e\nTYPE: GTSP\nDIMENSION: 3\nGTSP_SETS: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\n";
  const std::string sets = "GTSP_SET_SECTION:\n1 1 -1\n2 2 -1\n3 3 -1\nEOF\n";
  GtspInstance inst;
  std::string error;
  ASSERT_TRUE(parse(
      head + "EDGE_WEIGHT_FORMAT: UPPER_DIAG_ROW\nEDGE_WEIGHT_SECTION\n0 1 2\n0 3\n0\n" + sets,
      &inst, &error))
      << error;
  EXPECT_EQ(inst.problem.cost(0, 1), 1.0);
  EXPECT_EQ(inst.problem.cost(2, 0), 2.0);
  EXPECT_EQ(inst.problem.cost(1, 2), 3.0);
  EXPECT_EQ(inst.problem.cost(2, 1), 3.0);
  ASSERT_TRUE(parse(head +
                        "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
                        "0 1 2\n4 0 3\n5 6 0\n" +
                        sets,
                    &inst, &error))
      << error;
  EXPECT_EQ(inst.problem.cost(0, 2), 2.0);
  EXPECT_EQ(inst.problem.cost(2, 0), 5.0);  // asymmetric kept
  EXPECT_EQ(inst.problem.cost(2, 1), 6.0);
  // Weights may wrap lines arbitrarily.
  ASSERT_TRUE(parse(head +
                        "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
                        "0 1 2 4\n0 3 5 6 0\n" +
                        sets,
                    &inst, &error))
      << error;
  EXPECT_EQ(inst.problem.cost(1, 2), 3.0);
}

// The TYPE lines of the public GTSPLIB collections: a note in parentheses after the type,
// and TSP in files that carry GTSP_SETS.
TEST(GtspIo, AcceptsTypeNotesAndTspTypesWithSets) {
  const std::string line = "TYPE : GTSP\n";
  const struct {
    const char* type_line;
    const char* type;
    const char* note;
  } cases[] = {
      {"TYPE : GTSP (M.~Hofmeister)\n", "GTSP", "M.~Hofmeister"},
      {"TYPE: TSP (GTSP instance by Fischetti et al.)\n", "TSP",
       "GTSP instance by Fischetti et al."},
      {"TYPE : agtsp(asymmetric)\n", "AGTSP", "asymmetric"},
      {"TYPE : ATSP\n", "ATSP", ""},
      {"TYPE : GTSP ( )\n", "GTSP", ""},
  };
  for (const auto& c : cases) {
    std::string text = kEuc;
    text.replace(text.find(line), line.size(), c.type_line);
    GtspInstance inst;
    std::string error;
    ASSERT_TRUE(parse(text, &inst, &error)) << c.type_line << error;
    EXPECT_EQ(inst.type, c.type);
    EXPECT_EQ(inst.type_note, c.note);
    EXPECT_EQ(inst.problem.clusters.size(), 2u);
    EXPECT_EQ(inst.problem.cost(0, 1), 5.0);
  }
  // Still rejected, on the TYPE line: another problem type, text outside parentheses, an
  // unclosed note, a note without a type.
  for (const char* bad_line : {"TYPE : CVRP (Augerat)\n", "TYPE : GTSP by hand\n",
                               "TYPE : GTSP (unclosed\n", "TYPE : (GTSP)\n"}) {
    std::string text = kEuc;
    text.replace(text.find(line), line.size(), bad_line);
    GtspInstance inst;
    std::string error;
    EXPECT_FALSE(parse(text, &inst, &error)) << bad_line;
    EXPECT_NE(error.find("test.gtsp:2: unsupported TYPE"), std::string::npos) << error;
  }
  // A TSP file without GTSP_SETS is no GTSP instance.
  std::string tsp = kEuc;
  tsp.replace(tsp.find(line), line.size(), "TYPE : TSP (plain)\n");
  tsp.replace(tsp.find("GTSP_SETS : 2\n"), 14, "");
  GtspInstance inst;
  std::string error;
  EXPECT_FALSE(parse(tsp, &inst, &error));
  EXPECT_NE(error.find("GTSP_SETS"), std::string::npos) << error;
}

TEST(GtspIo, MalformedFilesGiveTheLine) {
  GtspInstance inst;
  std::string error;
  std::string bad = kEuc;
  bad.replace(bad.find("3 1 1"), 5, "3 1 x");  // line 9
  EXPECT_FALSE(parse(bad, &inst, &error));
  EXPECT_NE(error.find("test.gtsp:9:"), std::string::npos) << error;
  EXPECT_NE(error.find("coordinate"), std::string::npos) << error;

  bad = kEuc;
  bad.replace(bad.find("2 2 4 -1"), 8, "2 2 9 -1");  // line 13: node out of range
  EXPECT_FALSE(parse(bad, &inst, &error));
  EXPECT_NE(error.find(":13:"), std::string::npos) << error;

  bad = kEuc;
  bad.replace(bad.find("EDGE_WEIGHT_TYPE : EUC_2D"), 25, "EDGE_WEIGHT_TYPE : GEOM");  // line 5
  EXPECT_FALSE(parse(bad, &inst, &error));
  EXPECT_NE(error.find(":5:"), std::string::npos) << error;

  bad = kEuc;
  bad.replace(bad.find("2 2 4 -1\nEOF\n"), 13, "2 2 4\n");  // missing -1 at the end
  EXPECT_FALSE(parse(bad, &inst, &error));
  EXPECT_NE(error.find("missing -1"), std::string::npos) << error;

  EXPECT_FALSE(parse("NAME: x\nFOO: 1\n", &inst, &error));
  EXPECT_NE(error.find(":2:"), std::string::npos) << error;

  EXPECT_FALSE(readGtsplib("/nonexistent/file.gtsp", &inst, &error));
  EXPECT_NE(error.find("cannot open"), std::string::npos);
}

TEST(GtspIo, Reads39rat195) {
  // A copy of the GTSPLIB instance is kept under test/, so that every clone runs this.
  const std::string path = std::string(AMVS_SOURCE_DIR) + "/test/unit/planning/data/39rat195.gtsp";
  ASSERT_TRUE(std::ifstream(path).good()) << "no " << path;
  GtspInstance inst;
  std::string error;
  ASSERT_TRUE(readGtsplib(path, &inst, &error)) << error;
  EXPECT_EQ(inst.problem.num_nodes, 195);
  EXPECT_EQ(inst.problem.clusters.size(), 39u);
  std::string why;
  EXPECT_TRUE(inst.problem.isValid(&why)) << why;
}

}  // namespace
}  // namespace planning
}  // namespace active_mvs
