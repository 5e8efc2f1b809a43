// make_constraint.h: the one function plan_sphere.cpp needs from the exported model (see learned_constraint.cpp).
#ifndef LEARNED_CONSTRAINTS_TESTS_MAKE_CONSTRAINT_H
#define LEARNED_CONSTRAINTS_TESTS_MAKE_CONSTRAINT_H

#include <ompl/base/Constraint.h>

/** A new instance of the exported learned constraint. */
ompl::base::ConstraintPtr makeLearnedConstraint();

#endif
