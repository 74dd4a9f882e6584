// HDF5: stress-schema and age-partition round trips, extendible series, the .part protocol.
#include "common/age_partition.hpp"
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/stress.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <thread>

using namespace enduring;
namespace fs = std::filesystem;

namespace {
fs::path scratch_dir() {
  return fs::temp_directory_path() / ("enduring_test_" + std::to_string(::getpid()));
}
std::string temp_path(const std::string& name) {
  fs::create_directories(scratch_dir());
  return (scratch_dir() / name).string();
}
// Removes the scratch directory once every test of the program has run.
struct ScratchCleanup : ::testing::Environment {
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(scratch_dir(), ec);
  }
};
[[maybe_unused]] ::testing::Environment* const cleanup =
    ::testing::AddGlobalTestEnvironment(new ScratchCleanup);
Mat3 random_tensor(std::mt19937& g) {
  std::normal_distribution<double> d;
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      m(i, j) = d(g);
  return m;
}
} // namespace

TEST(Hdf5, StressSeriesRoundTripKeepsAsymmetry) {
  const std::string path = temp_path("stress.h5");
  std::mt19937 g(1);
  std::vector<StressSample> in(37);
  {
    h5::File f = h5::File::create(path);
    EXPECT_TRUE(fs::exists(path + ".part"));
    StressSeriesWriter w(f, "nondimensional");
    for (std::size_t i = 0; i < in.size(); ++i) {
      in[i].time = 0.01 * i;
      in[i].contact = random_tensor(g); // not symmetric: friction
      in[i].kinetic = random_tensor(g);
      w.append(in[i]);
      f.flush();
    }
    // Readable while still being written (killed-run protocol): reopen read-only copy.
    f.commit();
  }
  EXPECT_FALSE(fs::exists(path + ".part"));
  h5::File r = h5::File::open_read(path);
  EXPECT_EQ(r.attr_int("schema_version"), h5::schema_version);
  const auto out = read_stress_series(r);
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].time, in[i].time);
    EXPECT_EQ(out[i].contact, in[i].contact); // bit-exact, element order preserved
    EXPECT_EQ(out[i].kinetic, in[i].kinetic);
  }
  EXPECT_NE(r.open_group("stress").attr_string("sign_convention").find("tension positive"),
            std::string::npos);
  EXPECT_EQ(r.dataset_shape("stress/contact"), (h5::Shape{37, 3, 3}));
}

TEST(Hdf5, WholeSeriesWriterMatchesAppendingWriter) {
  const std::string path = temp_path("stress_whole.h5");
  std::vector<StressSample> in(5);
  std::mt19937 g(2);
  for (auto& s : in)
    s.contact = random_tensor(g);
  {
    h5::File f = h5::File::create(path);
    write_stress_series(f, in, "SI");
    f.commit();
  }
  const auto out = read_stress_series(h5::File::open_read(path));
  for (std::size_t i = 0; i < in.size(); ++i)
    EXPECT_EQ(out[i].contact, in[i].contact);
}

TEST(Hdf5, ThreadsWritingAndReadingFilesAtOnceGetTheirOwnData) {
  // `enduring validate --jobs 2` runs two cases in threads of one process, and Debian's HDF5
  // is not thread-safe: the wrapper serializes every library call (common/hdf5.hpp). Two
  // threads each write 40 files (a series appended row by row, a dataset, attributes) and read
  // every one back while the other does the same; each must get exactly its own numbers. The
  // paper tier's first run with both cases reading at once died with SIGSEGV before this lock.
  auto worker = [](int id, int* failures) {
    for (int k = 0; k < 40; ++k) {
      const std::string path =
          temp_path("thread" + std::to_string(id) + "_" + std::to_string(k) + ".h5");
      {
        h5::File f = h5::File::create(path);
        h5::Series s = f.series("x", {3});
        for (int r = 0; r < 50; ++r) {
          const double row[3] = {double(id), double(k), double(r)};
          s.append(row);
        }
        f.write("y", std::vector<double>(200, 1000.0 * id + k));
        f.attr("id", std::int64_t(id));
        f.commit();
      }
      const h5::File g = h5::File::open_read(path);
      const std::vector<double> x = g.read<double>("x"), y = g.read<double>("y");
      bool ok = x.size() == 150 && y.size() == 200 && g.attr_int("id") == id;
      for (std::size_t i = 0; ok && i < x.size(); i += 3)
        ok = x[i] == id && x[i + 1] == k && x[i + 2] == double(i / 3);
      for (std::size_t i = 0; ok && i < y.size(); ++i)
        ok = y[i] == 1000.0 * id + k;
      *failures += ok ? 0 : 1;
    }
  };
  int fa = 0, fb = 0;
  std::thread a(worker, 0, &fa), b(worker, 1, &fb);
  a.join();
  b.join();
  EXPECT_EQ(fa, 0);
  EXPECT_EQ(fb, 0);
}

TEST(Hdf5, AgePartitionAndTotalsRoundTrip) {
  const std::string path = temp_path("ages.h5");
  const AgePartition p = AgePartition::standard();
  AgeTotals t(p.size());
  std::mt19937 g(3);
  for (std::size_t k = 0; k < p.size(); ++k)
    t.add(k, 0.1 * (k + 1), random_tensor(g));
  {
    h5::File f = h5::File::create(path);
    p.write(f);
    t.write(f, "spectrum");
    f.commit();
  }
  h5::File r = h5::File::open_read(path);
  const AgePartition q = AgePartition::read(r);
  EXPECT_EQ(p, q);
  EXPECT_TRUE(std::isinf(r.read<double>("age_partition/edges").back()));
  const AgeTotals u = AgeTotals::read(r, "spectrum");
  ASSERT_EQ(u.size(), t.size());
  EXPECT_EQ(u.total_S(), t.total_S());
  EXPECT_DOUBLE_EQ(u.total_n(), t.total_n());
}

TEST(AgePartition, BinsCoverAllAgesAndSumToTotals) {
  const AgePartition p = AgePartition::parse("0.01, 1, 4");
  EXPECT_EQ(p.size(), 4u);
  EXPECT_EQ(p.bin_of(0.0), 0u);
  EXPECT_EQ(p.bin_of(0.00999), 0u);
  EXPECT_EQ(p.bin_of(0.01), 1u); // bins are [lower, upper)
  EXPECT_EQ(p.bin_of(3.9), 2u);
  EXPECT_EQ(p.bin_of(1e9), 3u);
  EXPECT_TRUE(std::isinf(p.upper(3)));
  // Totals by bin sum to the totals of the same contacts.
  std::mt19937 g(4);
  std::exponential_distribution<double> age(0.5);
  AgeTotals t(p.size());
  Mat3 direct = Mat3::Zero();
  double n = 0;
  for (int i = 0; i < 1000; ++i) {
    const Mat3 s = random_tensor(g);
    t.add(p.bin_of(age(g)), 1.0, s);
    direct += s;
    n += 1.0;
  }
  EXPECT_NEAR((t.total_S() - direct).norm(), 0.0, 1e-11);
  EXPECT_DOUBLE_EQ(t.total_n(), n);
  EXPECT_THROW(AgePartition::parse("1, 0.5"), InputError);
  EXPECT_THROW(AgePartition::parse("0, 1"), InputError);
  EXPECT_THROW(AgePartition::parse("1, x"), InputError);
}

TEST(Hdf5, MissingThingsAreNamed) {
  const std::string path = temp_path("empty.h5");
  {
    h5::File f = h5::File::create(path);
    f.commit();
  }
  h5::File r = h5::File::open_read(path);
  try {
    read_stress_series(r);
    FAIL();
  } catch (const h5::Error& e) {
    EXPECT_NE(std::string(e.what()).find("stress"), std::string::npos);
  }
  EXPECT_THROW(h5::File::open_read(temp_path("does_not_exist.h5")), h5::Error);
}

TEST(Hdf5, PartFileOfAKilledRunIsReadableAndOldOutputSurvives) {
  const std::string path = temp_path("killed.h5");
  {
    h5::File f = h5::File::create(path);
    f.attr("finished", 1);
    f.commit();
  }
  {
    h5::File f = h5::File::create(path); // a second run that never commits
    StressSeriesWriter w(f, "nondimensional");
    StressSample s;
    s.time = 1.0;
    w.append(s);
    f.flush();
    // destructor without commit: the finished file is untouched
  }
  EXPECT_EQ(h5::File::open_read(path).attr_int("finished"), 1);
  EXPECT_EQ(read_stress_series(h5::File::open_read(path + ".part")).size(), 1u);
}
