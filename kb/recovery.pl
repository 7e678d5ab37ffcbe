:- module(kb_recovery,
          [ plan_recovery/5,        % +Run, +Goals, +Current, +Tried, -Plan
            goal_holds/3            % +Run, +Current, +Goal
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/3]).
:- use_module(library(apply), [maplist/3, exclude/3]).
:- use_module(library(yall), [(>>)/3, (>>)/4]).
:- use_module(library(error), [domain_error/2]).
:- use_module(world, [with_model/3]).
:- use_module(models, [conditions/1, condition/1, apply_postcondition/5,
                       update_fact/3, compare_models/5, fact_text/2]).
:- use_module(language, [normal_instruction/3, primitive/1, instruction_text/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(rulebase, [recovery_rule_in_order/4, rule_public_id/2, rule_set_version/1]).
:- use_module(vocabulary, [enter_rule/2, leave_rule/1]).
:- use_module(rules, []).

/** <module> The recovery inference: from a discrepancy to a plan and its proof

A goal is a fact CurrentModel lacks (or `not F` for a fact it should not
have). plan_recovery/5 finds the first recovery rule

    to_obtain G.. when S.. do R..

such that

  1. some G unifies with one of the goals (goals in the order given),
  2. every S holds in CurrentModel (binding the rule's variables),
  3. the actions R can be planned: `compute(K)` asks "knowing that"
     knowledge, `revise(F)` corrects the model, compound actions expand
     (compound_action/2), and an instruction whose precondition does not
     hold in the model as planned so far makes that precondition a new
     goal, obtained by the same search one level deeper.

Rules are tried in the order of kb_rulebase:recovery_rule_in_order/4
(rules users added first, oldest first; then the built-in ones in file
order); for each rule the goals in the order given; the first plan found
is the plan. The search is bounded by
max_recovery_depth (nested goals), a loop check (a goal is never pursued
inside itself) and max_plan_steps; plans listed in Tried are skipped, so a
plan that already failed is not tried again.

The plan comes with its proof: the rule (its name, `rule_id` as GET /rules
lists it, and `rules_version`, the version of the rule set it was found
in), the bindings of the rule's variables (by the names its author gave
them), the conditions that held, the knowledge computed and the proofs of
nested goals.
*/

%!  plan_recovery(+Run, +Goals:list, +Current:list, +Tried:list, -Plan) is semidet.
%
%   Plan is plan(Goal, Steps, Resume, Proof): Steps a list of normalised
%   instructions, revise(Fact) and stop(Reason); Resume `default`, `retry`,
%   `next` or at(Label); Proof a dict (see the module doc).
plan_recovery(Run, Goals, Current, Tried, plan(Goal, Steps, Resume, Proof)) :-
    kb_setting(max_recovery_depth, Depth),
    kb_setting(max_plan_steps, MaxSteps),
    obtain(Goals, Goals, Goal, Run, Current, Depth, Steps, _, Resume, Proof),
    length(Steps, N), N =< MaxSteps,
    \+ memberchk(Steps, Tried), !.

% obtain(+Candidates, +Stack, -Goal, +Run, +Model, +Depth, -Steps, -Model,
%        -Resume, -Proof)
% Rules in order, then for each rule the candidate goals in order. Stack
% holds the goals being pursued (the loop check).
obtain(Candidates, Stack, Goal, Run, M0, Depth, Steps, M, Resume, Proof) :-
    recovery_rule_in_order(Name, to_obtain Gs when Ss do Rs, VNs, Id),
    member(Goal, Candidates),
    member(G, Gs),
    G = Goal,
    enter_rule(Id, Outer),
    with_model(Run, M0, conditions(Ss)),
    actions(Rs, Run, M0, Depth, Stack, Steps, M, default, Resume, Computed, Subproofs),
    leave_rule(Outer),
    rule_public_id(Id, RuleId),
    rule_set_version(Version),
    maplist(fact_text, Ss, Held),
    maplist(fact_text, Computed, ComputedText),
    bindings_dict(VNs, Bindings),
    fact_text(Goal, GoalText),
    maplist(step_text, Steps, StepTexts),
    Proof = _{rule: Name, rule_id: RuleId, rules_version: Version,
              goal: GoalText, bindings: Bindings,
              conditions: Held, computed: ComputedText,
              steps: StepTexts, subgoals: Subproofs}.

actions([], _, M, _, _, [], M, R, R, [], []).
actions([A|As], Run, M0, D, Stack, Steps, M, R0, R, Computed, Proofs) :-
    action(A, Run, M0, D, Stack, S1, M1, R0, R1, C1, P1),
    actions(As, Run, M1, D, Stack, S2, M, R1, R, C2, P2),
    append(S1, S2, Steps),
    append(C1, C2, Computed),
    append(P1, P2, Proofs).

action(A, _, _, _, _, _, _, _, _, _, _) :-
    var(A), !,
    fail.
action(compute(K), Run, M, _, _, [], M, R, R, [K], []) :- !,
    with_model(Run, M, condition(K)), !.
action(revise(F), Run, M0, _, _, [revise(F)], M, R, R, [], []) :- !,
    with_model(Run, M0, ground(F)),
    update_fact(F, M0, M).
action(resume(Where), _, M, _, _, [], M, _, Where, [], []) :- !,
    must_be_resume(Where).
action(stop(Reason), _, M, _, _, [stop(Reason)], M, R, R, [], []) :- !.
action(A, Run, M0, D, Stack, Steps, M, R0, R, C, P) :-
    with_model(Run, M0, kb_rules:compound_action(A, Sub)), !,
    actions(Sub, Run, M0, D, Stack, Steps, M, R0, R, C, P).
action(I0, Run, M0, D, Stack, Steps, M, R, R, [], Proofs) :-
    normal_instruction(Run, I0, I), !,
    primitive(I),
    with_model(Run, M0, kb_rules:prec(I, Precs)), !,
    establish(Precs, Run, M0, D, Stack, Before, M1, Proofs),
    apply_postcondition(Run, I, M1, anticipate, M),
    append(Before, [I], Steps).

must_be_resume(W) :-
    (   memberchk(W, [retry, next]) -> true
    ;   W = at(L), atom(L) -> true
    ;   domain_error(resume_point, W)
    ).

% Preconditions that do not hold become goals, one level deeper.
establish([], _, M, _, _, [], M, []).
establish([P|Ps], Run, M0, D, Stack, Steps, M, Proofs) :-
    (   with_model(Run, M0, condition(P))
    ->  S1 = [], M1 = M0, P1 = []
    ;   D > 0,
        \+ ( member(G, Stack), G =@= P ),
        D1 is D - 1,
        obtain([P], [P|Stack], P, Run, M0, D1, S1, M1, _, Proof),
        P1 = [Proof]
    ),
    establish(Ps, Run, M1, D, Stack, S2, M, P2),
    append(S1, S2, Steps),
    append(P1, P2, Proofs).

%!  goal_holds(+Run, +Current:list, +Goal) is semidet.
%
%   Goal is met by Current: within tolerance for sensed values, or as a
%   condition; `not F` when F is not.
goal_holds(Run, Current, not F) :- !,
    \+ goal_holds(Run, Current, F).
goal_holds(Run, Current, G) :-
    compare_models(Run, [G], Current, [], _), !.
goal_holds(Run, Current, G) :-
    with_model(Run, Current, condition(G)), !.

bindings_dict(VNs, Dict) :-
    exclude([N=_]>>sub_atom(N, 0, 1, _, '_'), VNs, Named),
    maplist([N=V, N-T]>>fact_text(V, T), Named, Pairs),
    dict_pairs(Dict, _, Pairs).

step_text(revise(F), T) :- !,
    fact_text(F, FT),
    format(string(T), "revise ~w", [FT]).
step_text(stop(R), T) :- !,
    format(string(T), "~w", [R]).
step_text(I, T) :-
    instruction_text(I, T).
