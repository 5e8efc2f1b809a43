// plan_sphere.cpp: plans with an exported learned constraint (`learned-constraints export MODEL --format cpp`)
// on the sphere problem with a narrow passage, in plain C++ OMPL.
//
// Problem: start (0, 0, -1), goal (0, 0, 1), both projected onto the learned manifold; the ring |z| < 0.1 is
// blocked except where |atan2(y, x)| < 0.15; ambient bounds [-2, 2]^3; ProjectedStateSpace + RRTConnect.
//
// Two translation units: this file (the planner; it does not depend on the model) and
// learned_constraint.cpp, which includes the exported header and defines makeLearnedConstraint().
// Build (OMPL 1.5 from Debian's libompl-dev, Eigen 3), with the exported folder on the include path:
//
//   g++ -O2 -std=c++14 -I/usr/include/ompl-1.5 -I/usr/include/eigen3 -c tests/cpp/plan_sphere.cpp
//   g++ -O2 -std=c++14 -I/usr/include/ompl-1.5 -I/usr/include/eigen3 -I EXPORT_DIR
//       -DLC_CONSTRAINT_HEADER='"LearnedSphereConstraint.h"' -DLC_CONSTRAINT_CLASS=LearnedSphereConstraint
//       -c tests/cpp/learned_constraint.cpp
//   g++ plan_sphere.o learned_constraint.o -o plan_sphere -lompl
//
// (the two -D options default to these values; tests/test_cpp_export.py builds it this way).
//
// Modes (stdout only carries results; exit status 0 solved / done, 1 not solved, 2 bad usage or input):
//   plan_sphere plan SEED SECONDS   solve, simplify and interpolate; prints "solved 1", "time <s>",
//                                   "states <n>", then one state per line (17 significant digits)
//   plan_sphere serve SEED SECONDS  seeds OMPL's RNG once, then answers every "solve" line on stdin with one
//                                   fresh solve: "solved <0|1> time <s> cpu <s> projections <n>" (OMPL's
//                                   solve time, the process CPU time of the solve, the number of
//                                   projections made; benchmarks/cpp_vs_python.py)
//   plan_sphere eval                reads points (d numbers each) from stdin; prints one line per point:
//                                   h (l numbers) then J row by row (l * d numbers), 17 significant digits
//   plan_sphere project             reads points (d numbers each) from stdin; projects each with the
//                                   constraint's project() (its default tolerance and iteration limit) and
//                                   prints one line per point: 1 or 0 (converged), then the landing point

#include "make_constraint.h"

#include <cmath>
#include <cstdint>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <ompl/base/ConstrainedSpaceInformation.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/constraint/ProjectedStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace
{
    int usage(const std::string &message)
    {
        std::cerr << "plan_sphere: " << message
                  << " (usage: plan_sphere plan SEED SECONDS | plan_sphere serve SEED SECONDS | plan_sphere eval | "
                     "plan_sphere project)\n";
        return 2;
    }

    /** The learned constraint, counting its projections (the benchmark's measure of work done). */
    class CountingConstraint : public ob::Constraint
    {
    public:
        explicit CountingConstraint(ob::ConstraintPtr inner)
          : ob::Constraint(inner->getAmbientDimension(), inner->getCoDimension(), inner->getTolerance())
          , inner_(std::move(inner))
        {
            setMaxIterations(inner_->getMaxIterations());
        }

        using ob::Constraint::function;
        using ob::Constraint::jacobian;
        using ob::Constraint::project;

        void function(const Eigen::Ref<const Eigen::VectorXd> &x, Eigen::Ref<Eigen::VectorXd> out) const override
        {
            inner_->function(x, out);
        }

        void jacobian(const Eigen::Ref<const Eigen::VectorXd> &x, Eigen::Ref<Eigen::MatrixXd> out) const override
        {
            inner_->jacobian(x, out);
        }

        bool project(Eigen::Ref<Eigen::VectorXd> x) const override
        {
            ++projections;
            return inner_->project(x);
        }

        mutable unsigned long projections = 0;

    private:
        ob::ConstraintPtr inner_;
    };

    /** The wall of the narrow passage: the ring |z| < 0.1 except the gap |atan2(y, x)| < 0.15. */
    bool isValid(const ob::State *state)
    {
        const Eigen::Map<Eigen::VectorXd> &x = *state->as<ob::ConstrainedStateSpace::StateType>();
        return !(std::abs(x[2]) < 0.1 && std::abs(std::atan2(x[1], x[0])) > 0.15);
    }

    void printRow(const double *values, std::size_t count, bool last)
    {
        for (std::size_t i = 0; i < count; ++i)
            std::printf(i + 1 < count || !last ? "%.17g " : "%.17g\n", values[i]);
    }

    /** Whitespace-separated numbers from stdin into numbers; false unless they are whole points of d numbers. */
    bool readPoints(unsigned int d, std::vector<double> &numbers)
    {
        double number;
        while (std::cin >> number)
            numbers.push_back(number);
        return std::cin.eof() && numbers.size() % d == 0;
    }

    int projectPoints()
    {
        const ob::ConstraintPtr constraint = makeLearnedConstraint();
        const ob::Constraint &base = *constraint;  // through the OMPL interface, as a planner calls it
        const unsigned int d = base.getAmbientDimension();
        std::vector<double> numbers;
        if (!readPoints(d, numbers))
            return usage("project expects whitespace-separated numbers, " + std::to_string(d) + " per point");
        Eigen::VectorXd x(d);
        for (std::size_t start = 0; start < numbers.size(); start += d)
        {
            x = Eigen::Map<const Eigen::VectorXd>(numbers.data() + start, d);
            std::printf("%d ", base.project(x) ? 1 : 0);
            printRow(x.data(), d, true);
        }
        return 0;
    }

    int evaluatePoints()
    {
        const ob::ConstraintPtr constraint = makeLearnedConstraint();
        const ob::Constraint &base = *constraint;  // through the OMPL interface, as a planner calls it
        const unsigned int d = base.getAmbientDimension();
        const unsigned int l = base.getCoDimension();
        std::vector<double> numbers;
        if (!readPoints(d, numbers))
            return usage("eval expects whitespace-separated numbers, " + std::to_string(d) + " per point");
        Eigen::VectorXd x(d), h(l);
        Eigen::MatrixXd J(l, d);
        for (std::size_t start = 0; start < numbers.size(); start += d)
        {
            x = Eigen::Map<const Eigen::VectorXd>(numbers.data() + start, d);
            base.function(x, h);
            base.jacobian(x, J);
            const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = J;
            printRow(h.data(), l, false);
            printRow(rows.data(), l * d, true);
        }
        return 0;
    }

    /** One fresh SimpleSetup and RRTConnect solve; prints the result (and with printPath the path). */
    int plan(double seconds, bool printPath)
    {
        const auto constraint = std::make_shared<CountingConstraint>(makeLearnedConstraint());
        const unsigned int d = constraint->getAmbientDimension();
        if (d != 3)
            return usage("the sphere problem needs a model with d = 3, this one has d = " + std::to_string(d));
        auto ambient = std::make_shared<ob::RealVectorStateSpace>(d);
        ob::RealVectorBounds bounds(d);
        bounds.setLow(-2);
        bounds.setHigh(2);
        ambient->setBounds(bounds);
        auto space = std::make_shared<ob::ProjectedStateSpace>(ambient, constraint);
        auto si = std::make_shared<ob::ConstrainedSpaceInformation>(space);
        og::SimpleSetup setup(si);
        setup.setStateValidityChecker(isValid);
        setup.setPlanner(std::make_shared<og::RRTConnect>(si));

        Eigen::VectorXd start(3), goal(3);
        start << 0, 0, -1;
        goal << 0, 0, 1;
        if (!constraint->project(start) || !constraint->project(goal))
        {
            std::cerr << "plan_sphere: the learned manifold has no point near the poles (projection failed)\n";
            return 2;
        }
        ob::ScopedState<> startState(space), goalState(space);
        startState->as<ob::ConstrainedStateSpace::StateType>()->copy(start);
        goalState->as<ob::ConstrainedStateSpace::StateType>()->copy(goal);
        setup.setStartAndGoalStates(startState, goalState);

        constraint->projections = 0;
        const std::clock_t started = std::clock();
        const ob::PlannerStatus status = setup.solve(seconds);
        const double cpuSeconds = static_cast<double>(std::clock() - started) / CLOCKS_PER_SEC;
        const bool solved = status == ob::PlannerStatus::EXACT_SOLUTION;
        if (!printPath)
        {
            std::printf("solved %d time %.9g cpu %.9g projections %lu\n", solved ? 1 : 0,
                        setup.getLastPlanComputationTime(), cpuSeconds, constraint->projections);
            std::fflush(stdout);
            return solved ? 0 : 1;
        }
        std::printf("solved %d\ntime %.9g\n", solved ? 1 : 0, setup.getLastPlanComputationTime());
        if (!solved)
            return 1;
        setup.simplifySolution();
        og::PathGeometric &path = setup.getSolutionPath();
        path.interpolate();
        std::printf("states %u\n", static_cast<unsigned int>(path.getStateCount()));
        for (std::size_t i = 0; i < path.getStateCount(); ++i)
        {
            const Eigen::Map<Eigen::VectorXd> &x = *path.getState(i)->as<ob::ConstrainedStateSpace::StateType>();
            printRow(x.data(), d, true);
        }
        return 0;
    }
}  // namespace

int main(int argc, char **argv)
{
    ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "eval" && argc == 2)
        return evaluatePoints();
    if (mode == "project" && argc == 2)
        return projectPoints();
    if ((mode == "plan" || mode == "serve") && argc == 4)
    {
        char *seedEnd = nullptr, *secondsEnd = nullptr;
        const unsigned long seed = std::strtoul(argv[2], &seedEnd, 10);
        const double seconds = std::strtod(argv[3], &secondsEnd);
        if (*seedEnd != '\0' || *secondsEnd != '\0' || !(seconds > 0))
            return usage("SEED must be a non-negative integer and SECONDS a number > 0");
        ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed));
        if (mode == "plan")
            return plan(seconds, true);
        std::string line;
        while (std::getline(std::cin, line))
        {
            if (line != "solve")
                return usage("serve expects lines 'solve', got '" + line + "'");
            if (plan(seconds, false) == 2)
                return 2;
        }
        return 0;
    }
    return usage("unknown mode or wrong number of arguments");
}
